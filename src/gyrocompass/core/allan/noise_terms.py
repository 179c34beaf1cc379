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

Two estimates are given: the slope read-offs of IEEE Std 952 (each from the one tau where the
curve's slope is closest to the term's), and a weighted least-squares fit of the whole model to
``log AVAR`` in which every point is weighted by its relative chi-square spread
``sqrt(2 / edf)`` (see :func:`_fit`).

All inputs are deviations in deg/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special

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

#: Slope read-offs are accepted where the log-log slope is within this of the term's slope.
SLOPE_TOLERANCE = 0.15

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
    i = int(np.argmin(err))
    if err[i] > SLOPE_TOLERANCE:
        return None
    t = float(taus[i])
    return NoiseTerm(
        name,
        to_unit(value_of(dev[i], t)),
        to_unit(value_of(lo[i], t)),
        to_unit(value_of(hi[i], t)),
        tau_s=t,
        note=f"slope {point[i]:+.2f} at tau {t:g} s",
    )


def _design(taus: np.ndarray) -> np.ndarray:
    """The five terms' Allan variances per unit squared coefficient: the model in one place."""
    return np.column_stack(
        [3.0 / taus**2, 1.0 / taus, np.full(taus.size, FLICKER_FLOOR_FACTOR**2), taus / 3.0, taus**2 / 2.0]
    )


def five_term_avar(taus_s, *, quantization_deg: float, arw_deg_rts: float, bias_instability_deg_s: float,
                   rrw_deg_s_rts: float, rate_ramp_deg_s2: float) -> np.ndarray:
    """The five-term model (module notes) at ``taus_s``: Allan variance, (deg/s)^2."""
    taus = np.atleast_1d(np.asarray(taus_s, dtype=float))
    coef = np.array([quantization_deg, arw_deg_rts, bias_instability_deg_s, rrw_deg_s_rts, rate_ramp_deg_s2]) ** 2
    return _design(taus) @ coef


def _fit(taus, avar, edf, confidence) -> dict[str, NoiseTerm]:
    """Fit the five-term model to log AVAR, each point weighted by its relative spread.

    The relative spread of a variance point is ``sqrt(2 / edf)``, floored at
    :data:`MODEL_ERROR_FLOOR` because no real sensor follows the five-term model more closely
    than that; the covariance is inflated by the reduced chi-square when the fit is worse than
    the spreads allow, so the intervals stay honest for a poor fit.
    """
    from scipy import optimize  # only the fit needs it

    A = _design(taus)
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
    cov = np.zeros((5, 5))
    if active.any():
        sub = J[:, active]
        cov[np.ix_(active, active)] = np.linalg.pinv(sub.T @ sub) * inflate
    out = {}
    for k, name in enumerate(_FIT_ORDER):
        to_unit = _FIT_TO_UNIT[name]
        c = coef[k]
        if c > 0:
            sd = math.sqrt(max(cov[k, k], 0.0))
            low = math.sqrt(max(c - z * sd, 0.0))
            high = math.sqrt(c + z * sd)
            out[name] = NoiseTerm(name, to_unit(math.sqrt(c)), to_unit(low), to_unit(high))
        else:
            bound = math.sqrt(max(z * math.sqrt(max(cov_full[k, k], 0.0)), 0.0))
            out[name] = NoiseTerm(name, 0.0, 0.0, to_unit(bound), note="not detected; high is an upper bound")
    return out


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
    fit = _fit(taus[start:], dev[start:] ** 2, edf[start:], confidence)
    return NoiseTerms(readoff, fit, floor, float(taus[i_min]), reached, confidence, float(taus[start]))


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
