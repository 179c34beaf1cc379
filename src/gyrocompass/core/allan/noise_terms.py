"""Gyro noise terms from an Allan deviation (IEEE Std 952-1997, annex C).

The Allan variance of a gyro's rate is modelled as the sum of five independent terms

``AVAR(tau) = 3 Q^2 / tau^2 + N^2 / tau + (2 ln 2 / pi) B^2 + K^2 tau / 3 + R^2 tau^2 / 2``

- ``Q`` angle quantisation noise (deg), slope -1 in log-log deviation;
- ``N`` angle random walk (deg/sqrt(s), reported in deg/sqrt(h)), slope -1/2, read at tau = 1 s;
- ``B`` bias instability (deg/s, reported in deg/h), the flat floor ``0.664 B``
  (``sqrt(2 ln 2 / pi) = 0.6643``);
- ``K`` rate random walk (deg/s/sqrt(s), reported in deg/h/sqrt(h)), slope +1/2, read at
  tau = 3 s;
- ``R`` rate ramp (deg/s^2, reported in deg/h^2), slope +1.

Two estimates are given: the slope read-offs of IEEE Std 952 (each from one tau where the
curve has the term's slope: of the points within :data:`SLOPE_BAND` of it, or as near as the
nearest, the one with the narrowest interval), and a weighted least-squares fit of the whole model to
``log AVAR`` in which every point is weighted by its relative chi-square spread
``sqrt(2 / edf)`` (see :func:`_fit`).

Where the data call for it the fit gains a sixth term, a first-order Gauss-Markov bias of
standard deviation ``sigma`` and correlation time ``T`` (the hump real MEMS show between their
white and flicker regions, which no sum of the five can make):

``AVAR_GM(tau) = (sigma^2 T^2 / tau^2) (2 tau / T - 3 + 4 e^{-tau/T} - e^{-2 tau/T})``.

The criterion: a likelihood-ratio test.  The six-term model is taken when it lowers the fit's
chi-square by more than :data:`GM_CHI2_DROP` = 13.8, the 99.9 % point of chi-square with two
degrees of freedom (the term brings two, sigma and T, the latter scanned over the record's taus,
coarse to fine: :func:`_scan_gm_tau`; the strict level pays for that scan).  On white noise it
then picks the term in none of 30 records of 50,000 samples, where Akaike's criterion picked it
in 7 %.

Either way the fit reports how far its model lies from the measured curve, in units
of each point's relative spread (about the half width of its 68 % interval): a model several
such units off is not the sensor's, whatever its terms say.

All inputs are deviations in deg/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyrocompass.core.conventions import (
    deg_rts_to_deg_rth,
    deg_s2_to_deg_h2,
    deg_s_rts_to_deg_h_rth,
    deg_s_to_deg_h,
)

#: Allan floor over bias instability for flicker noise: sqrt(2 ln 2 / pi) (IEEE Std 952).
FLICKER_FLOOR_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)

#: Relative accuracy below which the five-term model is not trusted to describe a real sensor.
MODEL_ERROR_FLOOR = 0.05

#: The drop of chi-square a Gauss-Markov term must buy (chi-square, 2 dof, 99.9 %).
GM_CHI2_DROP = 13.8

#: Slope read-offs are accepted where the log-log slope is within this of the term's slope.
SLOPE_TOLERANCE = 0.15

#: Of the points whose slope is within this of the term's (or as near as the nearest one), the
#: read-off takes the best-determined: the one with the narrowest interval.
SLOPE_BAND = 0.02

# name, slope, unit, (deviation, tau) -> value in deg units, conversion to the reported unit
_TERMS = {
    "quantization_deg": (-1.0, lambda s, t: s * t / math.sqrt(3.0), lambda v: v),
    "arw_deg_rth": (-0.5, lambda s, t: s * math.sqrt(t), deg_rts_to_deg_rth),
    "rrw_deg_h_rth": (0.5, lambda s, t: s * math.sqrt(3.0 / t), deg_s_rts_to_deg_h_rth),
    "rate_ramp_deg_h2": (1.0, lambda s, t: s * math.sqrt(2.0) / t, deg_s2_to_deg_h2),
}
_FIT_ORDER = ("quantization_deg", "arw_deg_rth", "bias_instability_deg_h", "rrw_deg_h_rth", "rate_ramp_deg_h2")
_FIT_TO_UNIT = {
    "quantization_deg": lambda v: v,
    "arw_deg_rth": deg_rts_to_deg_rth,
    "bias_instability_deg_h": deg_s_to_deg_h,
    "rrw_deg_h_rth": deg_s_rts_to_deg_h_rth,
    "rate_ramp_deg_h2": deg_s2_to_deg_h2,
}


@dataclass(frozen=True)
class NoiseTerm:
    """One noise coefficient with its interval, in the unit its name carries."""

    name: str
    value: float
    low: float
    high: float
    tau_s: float | None = None  # tau it was read at (read-offs)
    note: str = ""

    def as_dict(self) -> dict:
        """The term as plain JSON values."""
        return {"value": self.value, "low": self.low, "high": self.high, "tau_s": self.tau_s, "note": self.note}


@dataclass(frozen=True)
class NoiseTerms:
    """Noise terms by both methods, plus the Allan floor."""

    readoff: dict[str, NoiseTerm | None]
    fit: dict[str, NoiseTerm]
    floor_deg_s: float
    floor_tau_s: float
    floor_reached: bool
    confidence: float
    fit_tau_min_s: float = 0.0  # shortest tau the fit used
    model: str = "five-term"  # or "five-term + Gauss-Markov"
    misfit_max: float = 0.0  # the largest |log model - log measured| in units of the point's spread
    misfit_tau_s: float = 0.0  # where
    misfit_rms: float = 0.0
    fit_taus_s: tuple[float, ...] = ()  # the taus the fit used, and its residual at each (spreads)
    fit_residuals: tuple[float, ...] = ()

    def summary(self) -> dict:
        """The preferred value of each term: the read-off where the slope exists, else the fit."""
        out = {}
        for name in _FIT_ORDER:
            r = self.readoff.get(name)
            out[name] = r.value if r is not None else self.fit[name].value
        return out


def _readoff(name: str, taus: np.ndarray, dev: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> NoiseTerm | None:
    slope_target, value_of, to_unit = _TERMS[name]
    if taus.size < 2:
        return None
    ltau, ldev = np.log(taus), np.log(dev)
    seg = np.diff(ldev) / np.diff(ltau)  # slope between points i and i+1
    # The slope at a point: mean of its two neighbouring segments (one at the ends).
    point = np.empty(taus.size)
    point[0], point[-1] = seg[0], seg[-1]
    if taus.size > 2:
        point[1:-1] = 0.5 * (seg[:-1] + seg[1:])
    err = np.abs(point - slope_target)
    nearest = float(err.min())
    if nearest > SLOPE_TOLERANCE:
        return None
    # the nearest slope alone would take a long tau's point, few terms and a wide interval, as
    # soon as chance put its slope a hair nearer (white noise read at 0.256 s of a 5-s record, 14 %
    # low, where its slope at 1 ms was -0.49 and that point known to 1 %): among the points on the
    # slope, the one known best
    on_slope = np.flatnonzero(err <= max(nearest, SLOPE_BAND))
    with np.errstate(divide="ignore", invalid="ignore"):
        width = np.log(hi[on_slope] / lo[on_slope])
    i = int(on_slope[int(np.nanargmin(width))]) if np.isfinite(width).any() else int(np.argmin(err))
    t = float(taus[i])
    return NoiseTerm(
        name,
        to_unit(value_of(dev[i], t)),
        to_unit(value_of(lo[i], t)),
        to_unit(value_of(hi[i], t)),
        tau_s=t,
        note=f"slope {point[i]:+.2f} at tau {t:g} s",
    )


def _design(taus: np.ndarray, gm_tau_s: float | None = None) -> np.ndarray:
    """The terms' Allan variances per unit squared coefficient: the model in one place (a sixth
    column, the Gauss-Markov term of correlation time ``gm_tau_s``, when given)."""
    cols = [3.0 / taus**2, 1.0 / taus, np.full(taus.size, FLICKER_FLOOR_FACTOR**2), taus / 3.0, taus**2 / 2.0]
    if gm_tau_s is not None:
        cols.append(gauss_markov_avar_shape(taus, gm_tau_s))
    return np.column_stack(cols)


def gauss_markov_avar_shape(taus, time_constant_s: float) -> np.ndarray:
    """Allan variance of a first-order Gauss-Markov process of unit variance (module notes)."""
    x = np.asarray(taus, float) / time_constant_s
    small = x < 1e-4
    xs = np.where(small, 1.0, x)
    full = (2.0 / xs - 3.0 / xs**2 + 4.0 * np.exp(-xs) / xs**2 - np.exp(-2.0 * xs) / xs**2)
    return np.where(small, 2.0 * x / 3.0, full)


def five_term_avar(taus_s, *, quantization_deg: float, arw_deg_rts: float, bias_instability_deg_s: float,
                   rrw_deg_s_rts: float, rate_ramp_deg_s2: float) -> np.ndarray:
    """The five-term model (module notes) at ``taus_s``: Allan variance, (deg/s)^2."""
    taus = np.atleast_1d(np.asarray(taus_s, dtype=float))
    coef = np.array([quantization_deg, arw_deg_rts, bias_instability_deg_s, rrw_deg_s_rts, rate_ramp_deg_s2]) ** 2
    return _design(taus) @ coef


def _fit(taus, avar, edf, confidence, gm_tau_s: float | None = None) -> tuple[dict[str, NoiseTerm], float, np.ndarray, int]:
    """Fit the five-term model to log AVAR, each point weighted by its relative spread.

    The relative spread of a variance point is ``sqrt(2 / edf)``, floored at
    :data:`MODEL_ERROR_FLOOR` because no real sensor follows the five-term model more closely
    than that; the covariance is inflated by the reduced chi-square when the fit is worse than
    the spreads allow, so the intervals stay honest for a poor fit.
    """
    from scipy import optimize, special  # only the fit needs them (imported beside the pass: analysis/allan_analysis.start_analyses)

    A = _design(taus, gm_tau_s)
    n_terms = A.shape[1]
    rel = np.maximum(np.sqrt(2.0 / edf), MODEL_ERROR_FLOOR)
    # Start: non-negative linear fit of relative residuals.
    start, _ = optimize.nnls(A / (avar * rel)[:, None], 1.0 / rel)
    scale = np.where(start > 0, start, np.max(avar) / np.max(A, axis=0))

    def residual(p):
        model = A @ (p * scale)
        return (np.log(np.maximum(model, 1e-300)) - np.log(avar)) / rel

    def jac(p):
        model = np.maximum(A @ (p * scale), 1e-300)
        return (A * scale) / (model * rel)[:, None]

    p0 = np.where(start > 0, 1.0, 0.0)
    sol = optimize.least_squares(residual, p0, jac=jac, bounds=(0.0, np.inf), method="trf", x_scale="jac")
    coef = sol.x * scale
    J = jac(sol.x) / scale  # derivative with respect to the coefficients themselves
    dof = max(1, taus.size - int(np.count_nonzero(coef > 0)))
    inflate = max(1.0, float(np.sum(sol.fun**2)) / dof)
    z = float(special.ndtri(0.5 * (1.0 + confidence)))
    cov_full = np.linalg.pinv(J.T @ J) * inflate
    active = coef > 0
    cov = np.zeros((n_terms, n_terms))
    if active.any():
        sub = J[:, active]
        cov[np.ix_(active, active)] = np.linalg.pinv(sub.T @ sub) * inflate
    out = {}
    names = _FIT_ORDER + (("gm_bias_sd_deg_s",) if gm_tau_s is not None else ())
    for k, name in enumerate(names):
        to_unit = _FIT_TO_UNIT.get(name, lambda v: v)
        c = coef[k]
        if c > 0:
            sd = math.sqrt(max(cov[k, k], 0.0))
            low = math.sqrt(max(c - z * sd, 0.0))
            high = math.sqrt(c + z * sd)
            out[name] = NoiseTerm(name, to_unit(math.sqrt(c)), to_unit(low), to_unit(high))
        else:
            bound = math.sqrt(max(z * math.sqrt(max(cov_full[k, k], 0.0)), 0.0))
            out[name] = NoiseTerm(name, 0.0, 0.0, to_unit(bound), note="not detected; high is an upper bound")
    return out, float(np.sum(sol.fun**2)), np.asarray(sol.fun), int(np.count_nonzero(coef > 0))


def estimate_noise_terms(
    taus_s, dev_deg_s, ci_low_deg_s, ci_high_deg_s, edf, *, confidence: float = 0.683
) -> NoiseTerms:
    """IEEE Std 952 noise terms from an (overlapping) Allan deviation in deg/s.

    Parameters
    ----------
    taus_s : array, shape (n,)
        Averaging times, s.
    dev_deg_s, ci_low_deg_s, ci_high_deg_s : array, shape (n,)
        Allan deviation and its interval, deg/s (NaN entries are ignored).
    edf : array, shape (n,)
        Equivalent degrees of freedom of each point.
    confidence : float
        Confidence of the intervals (that of the deviation intervals).

    Returns
    -------
    NoiseTerms
    """
    taus = np.asarray(taus_s, float)
    dev = np.asarray(dev_deg_s, float)
    lo = np.asarray(ci_low_deg_s, float)
    hi = np.asarray(ci_high_deg_s, float)
    edf = np.asarray(edf, float)
    ok = np.isfinite(dev) & (dev > 0) & np.isfinite(edf) & (edf > 0)
    taus, dev, lo, hi, edf = taus[ok], dev[ok], lo[ok], hi[ok], edf[ok]
    if taus.size < 3:
        raise ValueError(f"noise terms need at least 3 taus with a deviation, got {taus.size}")
    readoff: dict[str, NoiseTerm | None] = {name: _readoff(name, taus, dev, lo, hi) for name in _TERMS}
    i_min = int(np.argmin(dev))
    floor = float(dev[i_min])
    reached = 0 < i_min < taus.size - 1
    readoff["bias_instability_deg_h"] = NoiseTerm(
        "bias_instability_deg_h",
        deg_s_to_deg_h(floor / FLICKER_FLOOR_FACTOR),
        deg_s_to_deg_h(float(lo[i_min]) / FLICKER_FLOOR_FACTOR),
        deg_s_to_deg_h(float(hi[i_min]) / FLICKER_FLOOR_FACTOR),
        tau_s=float(taus[i_min]),
        note="Allan floor / 0.664" + ("" if reached else "; floor not reached within the record: an upper bound"),
    )
    start = _first_fit_index(taus, dev)
    t_fit, v_fit, e_fit = taus[start:], dev[start:] ** 2, edf[start:]
    fit, chi2, resid, k = _fit(t_fit, v_fit, e_fit, confidence)
    model = "five-term"
    # the Gauss-Markov term, its correlation time scanned over the fitted taus (module notes)
    if t_fit.size >= 6:
        best = _scan_gm_tau(t_fit, v_fit, e_fit, confidence)
        if best is not None and chi2 - best[1] > GM_CHI2_DROP:
            fit, chi2, resid, k, T = best
            fit["gm_bias_tau_s"] = NoiseTerm("gm_bias_tau_s", T, math.nan, math.nan,
                                             note="correlation time, scanned on a grid of the record's taus")
            model = "five-term + Gauss-Markov"
    worst = int(np.argmax(np.abs(resid)))
    return NoiseTerms(readoff, fit, floor, float(taus[i_min]), reached, confidence, float(taus[start]), model,
                      float(abs(resid[worst])), float(t_fit[worst]), float(np.sqrt(np.mean(resid**2))),
                      tuple(float(t) for t in t_fit), tuple(float(r) for r in resid))


def _scan_gm_tau(t_fit, v_fit, e_fit, confidence):
    """The best six-term fit (the least chi-square with a Gauss-Markov term) over a grid of
    correlation times, four an octave between the fitted taus' third and last but one: every
    fourth first, then the grid's points within one of those steps of the best of them (all of
    them where none holds the term).  Returns (fit, chi-square, residuals, terms, T) or None."""
    grid = np.geomspace(t_fit[2], t_fit[-2], 4 * max(1, int(np.log2(t_fit[-2] / t_fit[2]))) + 1)
    fits: dict[int, tuple] = {}

    def at(i: int) -> None:
        if i not in fits and 0 <= i < grid.size:
            f6, c6, r6, k6 = _fit(t_fit, v_fit, e_fit, confidence, gm_tau_s=float(grid[i]))
            fits[i] = (f6, c6, r6, k6, float(grid[i]))

    def best() -> int | None:
        held = [i for i, f in fits.items() if f[0]["gm_bias_sd_deg_s"].value > 0]
        return min(held, key=lambda i: (fits[i][1], i)) if held else None

    for i in range(0, grid.size, 4):  # (the grid's last point among them: it has 4 k + 1)
        at(i)
    coarse = best()
    for i in range(grid.size) if coarse is None else range(coarse - 3, coarse + 4):
        at(i)
    i = best()
    return None if i is None else fits[i]


def _first_fit_index(taus: np.ndarray, dev: np.ndarray) -> int:
    """Skip the short taus flattened by the sensor's bandwidth, which no model term describes.

    A band-limited gyro's deviation is flatter than the white-noise slope -1/2 at taus of the
    order of its filter's time constant and steepens to -1/2 after; the leading points whose
    slope is above -0.4, followed by a point at -0.45 or steeper, are left out of the fit.
    """
    if taus.size < 5:
        return 0
    seg = np.diff(np.log(dev)) / np.diff(np.log(taus))
    i = 0
    while i < seg.size - 3 and seg[i] > -0.4 and np.any(seg[i + 1 :] <= -0.45):
        i += 1
    return i
