"""Confidence intervals of Allan-family deviations.

- Noise identification by the lag-1 autocorrelation (Riley and Greenhall, "Power law noise
  identification using the lag 1 autocorrelation", EFTF 2004; NIST SP 1065 section 5.6).
- Equivalent degrees of freedom by Greenhall's algorithm (Greenhall and Riley, "Uncertainty of
  stability variances based on finite differences", PTTI 2003, eqs. (7)-(13) and tables 1-3).
- Chi-square intervals of the deviation for a given confidence (NIST SP 1065 section 5.3).

Noise exponents ``alpha`` are those of the rate's power spectral density ``S_y(f) ~ f^alpha``:
2 white phase (e.g. quantisation of the angle), 1 flicker phase, 0 white rate noise (angle random
walk), -1 flicker rate noise (bias instability), -2 random-walk rate noise.
"""

from __future__ import annotations

import math

import numpy as np

#: The identification needs at least this many points (Riley and Greenhall 2004).
NOISE_ID_MIN_POINTS = 30

_J_MAX = 100

# Greenhall and Riley (2003), tables 1 and 2: (a0, a1) by alpha (rows 2..-4) and d (cols 1..3).
_NA = (math.nan, math.nan)
_TABLE1_MODIFIED = {
    2: [(2 / 3, 1 / 3), (7 / 9, 1 / 2), (22 / 25, 2 / 3)],
    1: [(0.840, 0.345), (0.997, 0.616), (1.141, 0.843)],
    0: [(1.079, 0.368), (1.033, 0.607), (1.184, 0.848)],
    -1: [_NA, (1.048, 0.534), (1.180, 0.816)],
    -2: [_NA, (1.302, 0.535), (1.175, 0.777)],
    -3: [_NA, _NA, (1.194, 0.703)],
    -4: [_NA, _NA, (1.489, 0.702)],
}
_TABLE2_UNMODIFIED = {
    2: [(3 / 2, 1 / 2), (35 / 18, 1.0), (231 / 100, 3 / 2)],
    1: [(78.6, 25.2), (790.0, 410.0), (9950.0, 6520.0)],
    0: [(2 / 3, 1 / 6), (2 / 3, 1 / 3), (7 / 9, 1 / 2)],
    -1: [_NA, (0.852, 0.375), (0.997, 0.617)],
    -2: [_NA, (1.079, 0.368), (1.033, 0.607)],
    -3: [_NA, _NA, (1.053, 0.553)],
    -4: [_NA, _NA, (1.302, 0.535)],
}
# Table 3: (b0, b1) for alpha = 1, unmodified, by d.
_TABLE3_FLICKER_PHASE = [(6.0, 4.0), (15.23, 12.0), (47.8, 40.0)]


def lag1_autocorrelation(z: np.ndarray) -> float:
    """Lag-1 autocorrelation ``r1`` of a series (NIST SP 1065 eq. 59)."""
    z = np.asarray(z, dtype=float)
    dz = z - z.mean()
    den = float(np.dot(dz, dz))
    if den == 0.0:
        return 0.0
    return float(np.dot(dz[:-1], dz[1:])) / den


def identify_alpha(bin_means: np.ndarray, *, dmax: int = 2) -> int:
    """Power-law exponent of rate data from the lag-1 autocorrelation of its bin means.

    Parameters
    ----------
    bin_means : ndarray
        Rate averaged over bins of the tau in question (at least 30 values).
    dmax : int
        Most differences to take: 2 for the Allan family, 3 for the Hadamard family.

    Returns
    -------
    int
        ``alpha`` in [-2, 2] for ``dmax = 2``, [-4, 2] for ``dmax = 3``.

    Notes
    -----
    After removing a linear trend, the series is differenced until ``delta = r1 / (1 + r1)`` falls
    below 0.25 (or ``dmax`` differences are taken); then ``alpha = -round(2 delta) - 2 d``.
    """
    z = np.asarray(bin_means, dtype=float)
    if z.size < NOISE_ID_MIN_POINTS:
        raise ValueError(f"noise identification needs >= {NOISE_ID_MIN_POINTS} points, got {z.size}")
    t = np.arange(z.size, dtype=float) - 0.5 * (z.size - 1)  # centred: the line's slope and level apart
    z = z - z.mean()
    z = z - (float(np.dot(t, z)) / float(np.dot(t, t))) * t
    d = 0
    while True:
        r1 = lag1_autocorrelation(z)
        delta = r1 / (1.0 + r1) if r1 > -1.0 else -1.0
        if delta < 0.25 or d >= dmax:
            alpha = -int(round(2.0 * delta)) - 2 * d
            lowest = -2 if dmax <= 2 else -4
            return int(min(2, max(lowest, alpha)))
        z = np.diff(z)
        d += 1
        if z.size < 3:
            return -2 * d


def _sw(t: np.ndarray, alpha: int) -> np.ndarray:
    """Eq. (7): the generalised autocovariance kernel for exponent alpha."""
    t = np.asarray(t, dtype=float)
    a = abs(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        log = np.where(a > 0, np.log(np.where(a > 0, a, 1.0)), 0.0)
    if alpha == 2:
        return -a
    if alpha == 1:
        return t**2 * log
    if alpha == 0:
        return a**3
    if alpha == -1:
        return t**4 * log
    if alpha == -2:
        return a**5
    if alpha == -3:
        return t**6 * log
    if alpha == -4:
        return a**7
    raise ValueError(f"alpha={alpha} is outside [-4, 2]")


def _sx(t, F: float, alpha: int):
    """Eq. (8)."""
    if math.isinf(F):
        return _sw(t, alpha + 2)
    return F * F * (2.0 * _sw(t, alpha) - _sw(t - 1.0 / F, alpha) - _sw(t + 1.0 / F, alpha))


def _sz(t, F: float, alpha: int, d: int):
    """Eq. (9): the d-th order difference of sx with binomial weights."""
    t = np.asarray(t, dtype=float)
    total = np.zeros_like(t)
    for k in range(-d, d + 1):
        w = (-1) ** k * math.comb(2 * d, d + k)
        total = total + w * _sx(t + k, F, alpha)
    return total


def _basic_sum(J: float, M: float, S: float, F: float, alpha: int, d: int) -> float:
    """Eq. (10)."""
    j = np.arange(1, int(J), dtype=float)
    first = float(_sz(0.0, F, alpha, d)) ** 2
    second = (1.0 - J / M) * float(_sz(J / S, F, alpha, d)) ** 2
    third = float(np.sum(2.0 * (1.0 - j / M) * _sz(j / S, F, alpha, d) ** 2)) if j.size else 0.0
    return first + second + third


def edf_greenhall(*, alpha: int, d: int, m: int, n_phase: int, overlapping: bool, modified: bool) -> float:
    """Equivalent degrees of freedom of a difference-based variance (Greenhall and Riley 2003).

    Parameters
    ----------
    alpha : int
        Power-law exponent of the rate, in [-4, 2]; needs ``alpha + 2 d > 1``.
    d : int
        Difference order: 2 for Allan and modified Allan, 3 for Hadamard.
    m : int
        Averaging factor.
    n_phase : int
        Number of phase points (rate samples + 1).
    overlapping, modified : bool
        The estimator: ``overlapping`` for OADEV, OHDEV and MDEV; ``modified`` for MDEV.

    Returns
    -------
    float
        The equivalent degrees of freedom (> 0).
    """
    alpha = int(alpha)
    if alpha + 2 * d <= 1:
        alpha = 2 - 2 * d  # the lowest exponent the estimator converges for
    F = 1.0 if modified else float(m)
    S = float(m) if overlapping else 1.0
    N = float(n_phase)
    L = m / F + m * d
    M = 1.0 + math.floor(S * (N - L) / m)
    if M < 1:
        return math.nan
    J = min(M, (d + 1) * S)
    r = M / S

    if modified:
        if J <= _J_MAX:
            inv = _basic_sum(J, M, S, 1.0, alpha, d) / (M * float(_sz(0.0, 1.0, alpha, d)) ** 2)
        elif r > d + 1:
            a0, a1 = _TABLE1_MODIFIED[alpha][d - 1]
            inv = (a0 - a1 / r) / r
        else:
            mp = _J_MAX / r
            inv = _basic_sum(_J_MAX, _J_MAX, mp, 1.0, alpha, d) / (_J_MAX * float(_sz(0.0, 1.0, alpha, d)) ** 2)
        return 1.0 / inv

    if alpha <= 0:
        if J <= _J_MAX:
            mp = float(m) if m * (d + 1) <= _J_MAX else math.inf
            inv = _basic_sum(J, M, S, mp, alpha, d) / (M * float(_sz(0.0, mp, alpha, d)) ** 2)
        elif r > d + 1:
            a0, a1 = _TABLE2_UNMODIFIED[alpha][d - 1]
            inv = (a0 - a1 / r) / r
        else:
            mp = _J_MAX / r
            inv = _basic_sum(_J_MAX, _J_MAX, mp, math.inf, alpha, d) / (
                _J_MAX * float(_sz(0.0, math.inf, alpha, d)) ** 2
            )
        return 1.0 / inv

    if alpha == 1:
        b0, b1 = _TABLE3_FLICKER_PHASE[d - 1]
        if J <= _J_MAX:
            inv = _basic_sum(J, M, S, float(m), 1, d) / (M * float(_sz(0.0, float(m), 1, d)) ** 2)
        elif r > d + 1:
            a0, a1 = _TABLE2_UNMODIFIED[1][d - 1]
            inv = (a0 - a1 / r) / (r * (b0 + b1 * math.log(m)) ** 2)
        else:
            mp = _J_MAX / r
            inv = _basic_sum(_J_MAX, _J_MAX, mp, mp, 1, d) / (_J_MAX * (b0 + b1 * math.log(m)) ** 2)
        return 1.0 / inv

    # alpha == 2, unmodified: eq. (13) in closed form once there are more than d strides.
    from scipy import special  # imported where used: the analysis needs it only after its passes

    a0 = special.comb(4 * d, 2 * d) / special.comb(2 * d, d) ** 2
    a1 = d / 2.0
    if math.ceil(r) > d or J > 10**6:
        return 1.0 / ((a0 - a1 / r) / M)
    inv = _basic_sum(J, M, S, float(m), 2, d) / (M * float(_sz(0.0, float(m), 2, d)) ** 2)
    return 1.0 / inv


def deviation_interval(dev: float, edf: float, confidence: float) -> tuple[float, float]:
    """Two-sided chi-square interval of a deviation (NIST SP 1065 eq. 43).

    ``var * edf / chi2((1+c)/2, edf) <= true var <= var * edf / chi2((1-c)/2, edf)``.
    """
    if not (math.isfinite(dev) and math.isfinite(edf) and edf > 0):
        return math.nan, math.nan
    # chi-square quantiles through the inverse regularised gamma function (scipy.special is
    # far lighter to import than scipy.stats, which matters for the streaming memory budget; imported
    # here, not at the module's top, since the intervals come after the pass: see analysis/allan_analysis.start_analyses)
    from scipy import special

    lo_q = 2.0 * special.gammaincinv(0.5 * edf, 0.5 * (1.0 + confidence))
    hi_q = 2.0 * special.gammaincinv(0.5 * edf, 0.5 * (1.0 - confidence))
    var = dev * dev
    return math.sqrt(var * edf / lo_q), math.sqrt(var * edf / hi_q)
