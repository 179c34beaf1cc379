"""Resolving the quadrant: fits over known stage angles (section 2.3 of Iozan et al. 2012).

The rate seen with the stage at angle ``theta_i`` is ``A cos(psi0 + theta_i) + c``, with
``psi0`` the heading of the stage's zero.  Written as ``a cos(theta) + b sin(theta) + c`` with
``a = A cos(psi0)``, ``b = -A sin(psi0)``, it is linear: a least-squares sine fit of known
frequency gives ``psi0 = atan2(-b, a)`` without sign ambiguity and, as ``sqrt(a^2 + b^2)``, the
observable Earth rate itself (so the latitude is checked).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gyrocompass.core.conventions import wrap_rad_pi
from gyrocompass.core.estimation.gls_fit import student_variance_scale
from gyrocompass.core.estimation.heading import HeadingEstimator, HeadingReport
from gyrocompass.core.estimation.measurements import DifferencedRate
from gyrocompass.core.estimation.noise_model import FilterTuning


@dataclass(frozen=True)
class SineFit:
    """Result of :func:`fit_sine` (radians, rad/s)."""

    psi0_rad: float
    psi0_var_rad2: float
    amplitude_rad_s: float
    amplitude_sd_rad_s: float
    offset_rad_s: float
    residual_sd_rad_s: float
    n: int


def _check_angles(angles: np.ndarray, values: np.ndarray, need: int) -> None:
    if angles.shape != values.shape or angles.ndim != 1:
        raise ValueError("angles and values must be 1-D arrays of the same length")
    if angles.size < need:
        raise ValueError(f"the fit needs at least {need} positions, got {angles.size}")
    if not (np.all(np.isfinite(angles)) and np.all(np.isfinite(values))):
        raise ValueError("angles and values must be finite")
    distinct = np.unique(np.round(np.mod(angles, 2 * math.pi), 9))
    if distinct.size < need:
        raise ValueError(
            f"the positions cover only {distinct.size} distinct angle(s); the fit needs {need} "
            "(all positions the same carries no heading information)"
        )


def fit_sine(angles_rad, values_rad_s, *, sigma_rad_s: float | None = None, offset: bool = True) -> SineFit:
    """Least-squares sine of known frequency, unknown phase, amplitude (and offset).

    Parameters
    ----------
    angles_rad : array
        Stage angles of the measurements, rad (clockwise from the stage zero).
    values_rad_s : array
        Measured rates (dwell means, or differenced rates of eq. 3), rad/s.
    sigma_rad_s : float, optional
        Standard deviation of one value; estimated from the residuals if omitted.  Then the
        variances are widened by ``(t / 2)^2``, ``t`` Student's quantile of the 95.45 % interval
        at the fit's degrees of freedom, so that twice their root is that interval's half-width:
        four pairs fitted with two unknowns would otherwise cover the truth in 82 % of runs, not
        95 % (2 degrees of freedom: t = 4.53; 8: 2.37; 44, a 450-deg sweep in 10-deg steps: 2.06).
    offset : bool
        Fit a constant offset too (the bias); pass False for differenced rates.
    """
    th = np.asarray(angles_rad, dtype=float)
    z = np.asarray(values_rad_s, dtype=float)
    p = 3 if offset else 2
    _check_angles(th, z, p)
    cols = [np.cos(th), np.sin(th)] + ([np.ones_like(th)] if offset else [])
    X = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(X, z, rcond=None)
    resid = z - X @ coef
    dof = th.size - p
    if sigma_rad_s is None:
        if dof <= 0:
            raise ValueError(f"with {th.size} positions and {p} unknowns the noise cannot be estimated; give sigma")
        sigma = math.sqrt(float(resid @ resid) / dof)
        widen = float(student_variance_scale(dof))
    else:
        sigma = float(sigma_rad_s)
        widen = 1.0
    cov = widen * sigma**2 * np.linalg.inv(X.T @ X)
    a, b = coef[0], coef[1]
    amp2 = a * a + b * b
    if amp2 == 0:
        raise ValueError("the fitted amplitude is zero: the heading is undefined")
    g = np.array([b / amp2, -a / amp2])  # d psi0 / d(a, b) for psi0 = atan2(-b, a)
    psi_var = float(g @ cov[:2, :2] @ g)
    ga = np.array([a, b]) / math.sqrt(amp2)
    amp_sd = math.sqrt(max(float(ga @ cov[:2, :2] @ ga), 0.0))
    return SineFit(
        psi0_rad=float(wrap_rad_pi(math.atan2(-b, a))),
        psi0_var_rad2=psi_var,
        amplitude_rad_s=math.sqrt(amp2),
        amplitude_sd_rad_s=amp_sd,
        offset_rad_s=float(coef[2]) if offset else 0.0,
        residual_sd_rad_s=sigma,
        n=int(th.size),
    )


def four_position_heading(z_north, z_east, z_south, z_west, *, sigma_rad_s: float, amplitude_rad_s: float):
    """Closed form for dwells at stage angles 0, 90, 180 and 270 deg.

    ``z(theta) = A cos(psi0 + theta) + b``: ``z0 - z180 = 2A cos(psi0)`` and
    ``z90 - z270 = -2A sin(psi0)``, so ``psi0 = atan2(-(z90 - z270), z0 - z180)``, with variance
    ``sigma^2 / (2 A^2)`` for independent dwell means of deviation ``sigma``.

    Returns ``(psi0_rad, var_rad2)``.
    """
    if amplitude_rad_s <= 0:
        raise ValueError(f"amplitude_rad_s={amplitude_rad_s} must be > 0 (latitude 90 deg has no north)")
    d1 = z_north - z_south
    d2 = z_east - z_west
    return float(wrap_rad_pi(math.atan2(-d2, d1))), sigma_rad_s**2 / (2.0 * amplitude_rad_s**2)


class SineFitEstimator(HeadingEstimator):
    """``sine-fit``: the sine of section 2.3 fitted to every pair so far (no offset: eq. 3 has
    cancelled the bias), each pair of deviation ``sqrt(R)``.  It needs no prior and resolves the
    quadrant, but needs pairs at two or more distinct angles; it does not steer a seek."""

    name = "sine-fit"
    steers = False

    def __init__(self, tuning: FilterTuning, **context: Any) -> None:
        super().__init__(tuning, **context)
        self.angles_rad: list[float] = []
        self.values_rad_s: list[float] = []

    def start(self, heading_of_zero_rad: float, var_rad2: float, stage_angle_rad: float) -> None:
        """The prior is not used."""
        self.angles_rad, self.values_rad_s = [], []

    def predict(self, rotation_rad: float) -> None:
        """Nothing to do: every pair carries its own stage angle."""

    def update(self, pair: DifferencedRate) -> None:
        """Keep the pair."""
        self.angles_rad.append(float(pair.stage_angle_rad))
        self.values_rad_s.append(float(pair.delta_omega_rad_s))

    def estimate(self) -> HeadingReport | None:
        """The fitted heading of the stage zero, or None with fewer than two distinct angles."""
        try:
            fit = fit_sine(self.angles_rad, self.values_rad_s, sigma_rad_s=math.sqrt(self.tuning.r_rate_rad2_s2),
                           offset=False)
        except ValueError:
            return None
        return HeadingReport(fit.psi0_rad, fit.psi0_var_rad2)

    def state_dict(self) -> dict[str, Any]:
        """The pairs."""
        return {"angles_rad": list(self.angles_rad), "values_rad_s": list(self.values_rad_s)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`."""
        try:
            angles = [float(v) for v in state["angles_rad"]]
            values = [float(v) for v in state["values_rad_s"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"sine-fit: malformed state ({exc})") from None
        if len(angles) != len(values):
            raise ValueError("sine-fit: malformed state (as many angles as values needed)")
        self.angles_rad, self.values_rad_s = angles, values
