"""Batch Gauss-Newton heading (eqs. (11)-(12) of Iozan et al. 2012).

Measurements ``z_i = A cos(psi_i + psi)`` (differenced rates of eq. 3 at known stage angles
``psi_i``) with i.i.d. errors of variance ``sigma^2``; the Jacobian is eq. (11),
``J_i = -A sin(psi_i + psi)``, and ``var psi ~ sigma^2 (J^T J)^{-1}``, eq. (12).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gyrocompass.core.conventions import wrap_rad_pi
from gyrocompass.core.estimation.heading import HeadingEstimator, HeadingReport
from gyrocompass.core.estimation.measurements import DifferencedRate
from gyrocompass.core.estimation.noise_model import FilterTuning


@dataclass(frozen=True)
class HeadingEstimate:
    """A batch heading fit: the heading, its variance (eq. 12), iterations and residual spread."""

    psi_rad: float
    var_rad2: float
    iterations: int
    residual_sd_rad_s: float


def gauss_newton_heading(
    angles_rad, values_rad_s, *, amplitude_rad_s: float, sigma_rad_s: float, psi0_rad: float, max_iter: int = 50
) -> HeadingEstimate:
    """Gauss-Newton for ``psi`` from a starting value (e.g. :func:`~.quadrant.fit_sine`).

    Raises
    ------
    ValueError
        With fewer than one measurement, a zero amplitude, or no heading information (every
        ``sin(psi_i + psi)`` zero: all positions north-south).
    """
    th = np.asarray(angles_rad, dtype=float)
    z = np.asarray(values_rad_s, dtype=float)
    if th.size < 1 or th.shape != z.shape:
        raise ValueError("gauss_newton_heading needs at least one measurement and matching arrays")
    if amplitude_rad_s <= 0:
        raise ValueError(f"amplitude_rad_s={amplitude_rad_s} must be > 0")
    psi = float(psi0_rad)
    it = 0
    for it in range(1, max_iter + 1):
        r = z - amplitude_rad_s * np.cos(th + psi)
        J = -amplitude_rad_s * np.sin(th + psi)
        jtj = float(J @ J)
        if jtj <= 1e-30 * amplitude_rad_s**2 * th.size:
            raise ValueError("no heading information: every position is north-south (sin(psi_i + psi) = 0)")
        step = float(J @ r) / jtj
        psi += step
        if abs(step) < 1e-12:
            break
    J = -amplitude_rad_s * np.sin(th + psi)
    r = z - amplitude_rad_s * np.cos(th + psi)
    return HeadingEstimate(
        psi_rad=float(wrap_rad_pi(psi)),
        var_rad2=sigma_rad_s**2 / float(J @ J),
        iterations=it,
        residual_sd_rad_s=math.sqrt(float(r @ r) / th.size),
    )


#: Starting points of the global search of :func:`global_heading_fit`, one a degree.
_GRID = np.linspace(-math.pi, math.pi, 360, endpoint=False)


def global_heading_fit(angles_rad, values_rad_s, *, amplitude_rad_s: float, sigma_rad_s: float,
                       prior_rad: float = 0.0) -> HeadingEstimate:
    """The least-squares heading over the whole circle: the deepest minimum of eq. (11)'s cost.

    The cost ``sum (z_i - A cos(psi_i + psi))^2`` is evaluated one degree apart, every local
    minimum of that grid is refined by :func:`gauss_newton_heading`, and the deepest wins; when
    two are equally deep (a single position cannot tell ``psi`` from ``-psi``), the one nearer
    ``prior_rad``.  The answer therefore depends on the data alone, not on a starting value.

    Raises
    ------
    ValueError
        As :func:`gauss_newton_heading`, when no minimum carries heading information.
    """
    th = np.asarray(angles_rad, dtype=float)
    z = np.asarray(values_rad_s, dtype=float)
    if th.size < 1 or th.shape != z.shape:
        raise ValueError("global_heading_fit needs at least one measurement and matching arrays")
    cost = np.sum((z[None, :] - amplitude_rad_s * np.cos(th[None, :] + _GRID[:, None])) ** 2, axis=1)
    is_min = (cost <= np.roll(cost, 1)) & (cost <= np.roll(cost, -1))
    found: list[tuple[float, HeadingEstimate]] = []
    last_error: ValueError | None = None
    for start in _GRID[is_min]:
        try:
            est = gauss_newton_heading(th, z, amplitude_rad_s=amplitude_rad_s, sigma_rad_s=sigma_rad_s,
                                       psi0_rad=float(start))
        except ValueError as exc:
            last_error = exc
            continue
        found.append((float(np.sum((z - amplitude_rad_s * np.cos(th + est.psi_rad)) ** 2)), est))
    if not found:
        raise last_error or ValueError("no heading information")
    # equally deep within rounding on the scale of the data: the one nearer the prior
    tol = 1e-9 * (float(z @ z) + th.size * amplitude_rad_s**2)
    deepest = min(c for c, _ in found)
    ties = [est for c, est in found if c <= deepest + tol]
    return min(ties, key=lambda e: abs(float(wrap_rad_pi(e.psi_rad - prior_rad))))


class BatchGNEstimator(HeadingEstimator):
    """``batch-gn``: all pairs so far fitted at once (eqs. 11-12) at the stage angles they were
    measured at.

    Each differenced rate first loses the bias change its pair's temperature difference explains
    (``delta_T / theta``, the EKF's second row of eq. 6), so the batch fit and the EKF use the
    same measurements; the variance is eq. (12) with ``sigma^2`` the differenced rate's
    ``R``.  The fit is global (:func:`global_heading_fit`): it needs no start and keeps no bias
    from early pairs far from the truth, but it has no answer before the pairs carry heading
    information, so it does not steer a seek.
    """

    name = "batch-gn"
    steers = False

    def __init__(self, tuning: FilterTuning) -> None:
        super().__init__(tuning)
        self.prior_rad = 0.0
        self.angles_rad: list[float] = []
        self.values_rad_s: list[float] = []
        self._cache: tuple[int, HeadingReport | None] | None = None

    def start(self, heading_of_zero_rad: float, var_rad2: float, stage_angle_rad: float) -> None:
        """Keep the prior only to choose between equally good fits (a single position)."""
        self.prior_rad = float(heading_of_zero_rad)
        self.angles_rad, self.values_rad_s, self._cache = [], [], None

    def predict(self, rotation_rad: float) -> None:
        """Nothing to do: every pair carries its own stage angle."""

    def update(self, pair: DifferencedRate) -> None:
        """Keep the pair, its rate compensated for the temperature difference."""
        z = pair.delta_omega_rad_s
        theta = self.tuning.theta_c_per_rad_s
        if theta is not None and math.isfinite(pair.delta_temp_c):
            z = z - pair.delta_temp_c / theta
        self.angles_rad.append(float(pair.stage_angle_rad))
        self.values_rad_s.append(float(z))

    def estimate(self) -> HeadingReport | None:
        """The global least-squares heading of the pairs so far (None without heading information)."""
        n = len(self.angles_rad)
        if self._cache is not None and self._cache[0] == n:
            return self._cache[1]
        report = None
        if n:
            try:
                est = global_heading_fit(self.angles_rad, self.values_rad_s, amplitude_rad_s=self.tuning.amplitude_rad_s,
                                         sigma_rad_s=math.sqrt(self.tuning.r_rate_rad2_s2), prior_rad=self.prior_rad)
                report = HeadingReport(est.psi_rad, est.var_rad2)
            except ValueError:
                report = None
        self._cache = (n, report)
        return report

    def state_dict(self) -> dict[str, Any]:
        """The prior and the (compensated) pairs."""
        return {"prior_rad": self.prior_rad, "angles_rad": list(self.angles_rad), "values_rad_s": list(self.values_rad_s)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`."""
        try:
            prior = float(state["prior_rad"])
            angles = [float(v) for v in state["angles_rad"]]
            values = [float(v) for v in state["values_rad_s"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"batch-gn: malformed state ({exc})") from None
        if len(angles) != len(values):
            raise ValueError("batch-gn: malformed state (as many angles as values needed)")
        self.prior_rad, self.angles_rad, self.values_rad_s, self._cache = prior, angles, values, None
