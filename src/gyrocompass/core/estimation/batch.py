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


#: Starting points of the global search, 10 deg apart: the cost is a trigonometric polynomial of
#: degree 2 (see :class:`HeadingSums`), with at most two minima, never closer than its grid.
_GRID = np.linspace(-math.pi, math.pi, 36, endpoint=False)
_BEFORE = np.roll(np.arange(_GRID.size), 1)
_AFTER = np.roll(np.arange(_GRID.size), -1)


@dataclass
class HeadingSums:
    """The sufficient statistics of eq. (11)'s least squares: the cost of every heading from six sums.

    With ``cos(t + psi) = cos t cos psi - sin t sin psi``, the cost
    ``f(psi) = sum (z_i - A cos(t_i + psi))^2`` is
    ``Szz - 2A (C cos psi - S sin psi) + A^2 (n + C2 cos 2psi - S2 sin 2psi) / 2`` with
    ``C = sum z cos t``, ``S = sum z sin t``, ``C2 = sum cos 2t``, ``S2 = sum sin 2t``, so adding a
    pair costs six additions and the fit over all pairs costs nothing more as the run grows.
    """

    n: int = 0
    szz: float = 0.0
    c: float = 0.0
    s: float = 0.0
    c2: float = 0.0
    s2: float = 0.0

    def add(self, angle_rad, value_rad_s) -> None:
        """Take one measurement at a stage angle (floats; or arrays, into sums that are arrays:
        a batch of runs' sums, :mod:`gyrocompass.campaigns.batched`)."""
        xp: Any = np if isinstance(angle_rad, np.ndarray) else math
        self.n += 1
        self.szz += value_rad_s * value_rad_s
        self.c += value_rad_s * xp.cos(angle_rad)
        self.s += value_rad_s * xp.sin(angle_rad)
        self.c2 += xp.cos(2.0 * angle_rad)
        self.s2 += xp.sin(2.0 * angle_rad)

    def run(self, r: int) -> HeadingSums:
        """Run ``r``'s sums of a batch's (whose fields are arrays over runs)."""
        n = self.n if isinstance(self.n, int) else int(self.n[r])
        return HeadingSums(n, *(float(np.asarray(getattr(self, k))[r]) for k in ("szz", "c", "s", "c2", "s2")))

    def cost(self, psi, a: float):
        """``f(psi)`` (array or float)."""
        return (self.szz - 2.0 * a * (self.c * np.cos(psi) - self.s * np.sin(psi))
                + 0.5 * a * a * (self.n + self.c2 * np.cos(2.0 * psi) - self.s2 * np.sin(2.0 * psi)))

    def information(self, psi: float, a: float) -> float:
        """``J^T J = A^2 sum sin^2(t_i + psi)`` (eq. 12's denominator over sigma^2)."""
        return 0.5 * a * a * (self.n - self.c2 * math.cos(2.0 * psi) + self.s2 * math.sin(2.0 * psi))

    def gauss_newton(self, psi: float, a: float, *, max_iter: int = 50) -> tuple[float, int]:
        """Gauss-Newton (eq. 11) from ``psi``: ``psi += J^T r / J^T J`` until the step is below 1e-12."""
        it = 0
        for it in range(1, max_iter + 1):
            jtj = self.information(psi, a)
            if jtj <= 1e-30 * a * a * max(self.n, 1):
                raise ValueError("no heading information: every position is north-south (sin(psi_i + psi) = 0)")
            jtr = (-a * (self.s * math.cos(psi) + self.c * math.sin(psi))
                   + 0.5 * a * a * (self.s2 * math.cos(2.0 * psi) + self.c2 * math.sin(2.0 * psi)))
            step = jtr / jtj
            psi += step
            if abs(step) < 1e-12:
                break
        return psi, it

    def to_list(self) -> list[float]:
        """The sums as plain numbers."""
        return [self.n, self.szz, self.c, self.s, self.c2, self.s2]

    @staticmethod
    def from_list(v: list) -> HeadingSums:
        """The sums :meth:`to_list` wrote; ValueError when malformed."""
        if not isinstance(v, list) or len(v) != 6 or isinstance(v[0], bool) or not isinstance(v[0], int) or v[0] < 0:
            raise ValueError("malformed heading sums")
        return HeadingSums(v[0], *(float(x) for x in v[1:]))


def global_heading_fit(angles_rad, values_rad_s, *, amplitude_rad_s: float, sigma_rad_s: float,
                       prior_rad: float = 0.0, prior_var_rad2: float | None = None, sums: HeadingSums | None = None,
                       near_rad: float | None = None) -> HeadingEstimate:
    """The least-squares heading over the whole circle: the deepest minimum of eq. (11)'s cost.

    The cost is evaluated 10 deg apart (in closed form, :class:`HeadingSums`), every local minimum
    of that grid is refined by Gauss-Newton, and the minimum with the highest posterior density
    wins: ``cost / sigma^2 + (psi - prior)^2 / prior_var``.  The estimate is the least-squares
    minimum itself (eqs. 11-12); the prior only chooses between minima, which pairs held near
    east need: their cost has a mirror minimum 180 deg away (west) that the data alone barely tell
    apart.  Without ``prior_var_rad2`` the deepest minimum wins, and the one nearer ``prior_rad``
    where two are equally deep (a single position cannot tell ``psi`` from ``-psi``).  ``sums`` may be given instead
    of the arrays; ``near_rad``, the last answer of a growing fit, is refined first, and the grid
    then only has to show whether another basin lies deeper.

    Raises
    ------
    ValueError
        When no minimum carries heading information (every position north-south).
    """
    if sums is None:
        th = np.asarray(angles_rad, dtype=float)
        z = np.asarray(values_rad_s, dtype=float)
        if th.size < 1 or th.shape != z.shape:
            raise ValueError("global_heading_fit needs at least one measurement and matching arrays")
        sums = HeadingSums()
        for t, v in zip(th.tolist(), z.tolist()):
            sums.add(t, v)
    if sums.n < 1:
        raise ValueError("global_heading_fit needs at least one measurement")
    a = amplitude_rad_s
    tol = 1e-9 * (sums.szz + sums.n * a * a)
    cost = sums.cost(_GRID, a)
    is_min = (cost <= cost[_BEFORE]) & (cost <= cost[_AFTER])
    found: list[tuple[float, float, int]] = []
    last_error: ValueError | None = None
    starts = _GRID[is_min].tolist()
    if near_rad is not None:
        try:
            psi, it = sums.gauss_newton(near_rad, a)
            found.append((float(sums.cost(psi, a)), psi, it))
            # only a basin whose grid point lies near this minimum's depth can hold a rival (with a
            # prior, within the prior's reach of it)
            reach = tol if prior_var_rad2 is None else tol + sigma_rad_s**2 * math.pi**2 / prior_var_rad2
            starts = [s for s, c in zip(starts, cost[is_min].tolist()) if c <= found[0][0] + reach
                      and abs(float(wrap_rad_pi(s - psi))) > 0.2]
        except ValueError:
            pass
    for start in starts:
        try:
            psi, it = sums.gauss_newton(start, a)
        except ValueError as exc:
            last_error = exc
            continue
        found.append((float(sums.cost(psi, a)), psi, it))
    if not found:
        raise last_error or ValueError("no heading information")
    if prior_var_rad2 is not None and prior_var_rad2 > 0:
        c, psi, it = min(found, key=lambda f: f[0] / sigma_rad_s**2
                         + float(wrap_rad_pi(f[1] - prior_rad)) ** 2 / prior_var_rad2)
    else:
        # equally deep within rounding on the scale of the data: the one nearer the prior
        deepest = min(c for c, _, _ in found)
        ties = [f for f in found if f[0] <= deepest + tol]
        c, psi, it = min(ties, key=lambda f: abs(float(wrap_rad_pi(f[1] - prior_rad))))
    return HeadingEstimate(psi_rad=float(wrap_rad_pi(psi)), var_rad2=sigma_rad_s**2 / sums.information(psi, a),
                           iterations=it, residual_sd_rad_s=math.sqrt(max(c, 0.0) / sums.n))


def compensated_rate_rad_s(delta_omega_rad_s, delta_temp_c, theta_c_per_rad_s: float | None):
    """A pair's differenced rate less what its temperature difference explains (eq. 6's second
    row: ``delta_b = delta_T / theta``), where it is known (floats, or arrays over runs)."""
    if theta_c_per_rad_s is None:
        return delta_omega_rad_s
    if isinstance(delta_temp_c, np.ndarray):
        return np.where(np.isfinite(delta_temp_c), delta_omega_rad_s - delta_temp_c / theta_c_per_rad_s,
                        delta_omega_rad_s)
    return delta_omega_rad_s - delta_temp_c / theta_c_per_rad_s if math.isfinite(delta_temp_c) else delta_omega_rad_s


class BatchGNEstimator(HeadingEstimator):
    """``batch-gn``: all pairs so far fitted at once (eqs. 11-12) at the stage angles they were
    measured at.

    Each differenced rate first loses the bias change its pair's temperature difference explains
    (``delta_T / theta``, the EKF's second row of eq. 6), so the batch fit and the EKF use the
    same measurements; the variance is eq. (12) with ``sigma^2`` the differenced rate's
    ``R``.  The fit is global (:func:`global_heading_fit`): it needs no start and keeps no bias
    from early pairs far from the truth, but it has no answer before the pairs carry heading
    information, so it does not steer a seek.  Its state is the six sums of :class:`HeadingSums`.
    """

    name = "batch-gn"
    steers = False

    def __init__(self, tuning: FilterTuning, **context: Any) -> None:
        super().__init__(tuning, **context)
        self.prior_rad = 0.0
        self.prior_var_rad2 = math.pi**2
        self.sums = HeadingSums()
        self._cache: tuple[int, HeadingReport | None] | None = None

    def start(self, heading_of_zero_rad: float, var_rad2: float, stage_angle_rad: float) -> None:
        """Keep the prior only to choose between the fit's minima (:func:`global_heading_fit`)."""
        self.prior_rad = float(heading_of_zero_rad)
        self.prior_var_rad2 = float(var_rad2)
        self.sums, self._cache = HeadingSums(), None

    def predict(self, rotation_rad: float) -> None:
        """Nothing to do: every pair carries its own stage angle."""

    def update(self, pair: DifferencedRate) -> None:
        """Take the pair, its rate compensated for the temperature difference."""
        z = compensated_rate_rad_s(pair.delta_omega_rad_s, pair.delta_temp_c, self.tuning.theta_c_per_rad_s)
        self.sums.add(float(pair.stage_angle_rad), float(z))

    def adopt(self, sums: HeadingSums) -> None:
        """Take the sums of pairs added elsewhere (a batch's, :meth:`HeadingSums.run`), as
        :meth:`update` would have left them."""
        self.sums, self._cache = sums, None

    def estimate(self) -> HeadingReport | None:
        """The global least-squares heading of the pairs so far (None without heading information)."""
        n = self.sums.n
        if self._cache is not None and self._cache[0] == n:
            return self._cache[1]
        report = None
        if n:
            last = self._cache[1] if self._cache is not None else None
            try:
                est = global_heading_fit(None, None, amplitude_rad_s=self.tuning.amplitude_rad_s,
                                         sigma_rad_s=math.sqrt(self.tuning.r_rate_rad2_s2), prior_rad=self.prior_rad,
                                         prior_var_rad2=self.prior_var_rad2, sums=self.sums,
                                         near_rad=None if last is None else last.heading_rad)
                report = HeadingReport(est.psi_rad, est.var_rad2)
            except ValueError:
                report = None
        self._cache = (n, report)
        return report

    def mirror(self) -> tuple[float, float] | None:
        """The rival of the estimate: the deepest other minimum of eq. (11)'s cost (the mirror that
        pairs held near one direction leave), as (heading, rad; its chi-square above the
        estimate's, with ``sigma^2`` the pairs' ``R``); None without an estimate or a rival.  The
        prior is left out: this asks what the data alone say."""
        report = self.estimate()
        if report is None:
            return None
        a = self.tuning.amplitude_rad_s
        sigma2 = self.tuning.r_rate_rad2_s2
        cost = self.sums.cost(_GRID, a)
        is_min = (cost <= cost[_BEFORE]) & (cost <= cost[_AFTER])
        best = float(self.sums.cost(report.heading_rad, a))
        rival: tuple[float, float] | None = None
        for start in _GRID[is_min].tolist():
            try:
                psi, _it = self.sums.gauss_newton(start, a)
            except ValueError:
                continue
            if abs(float(wrap_rad_pi(psi - report.heading_rad))) < 0.2:
                continue
            gap = (float(self.sums.cost(psi, a)) - best) / sigma2
            if rival is None or gap < rival[1]:
                rival = (float(wrap_rad_pi(psi)), gap)
        return rival

    def state_dict(self) -> dict[str, Any]:
        """The prior, the sums and the last answer (the next fit starts from it)."""
        last = None
        if self._cache is not None:
            n, report = self._cache
            last = [n, None if report is None else [report.heading_rad, report.var_rad2]]
        return {"prior_rad": self.prior_rad, "prior_var_rad2": self.prior_var_rad2, "sums": self.sums.to_list(),
                "last": last}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`."""
        try:
            prior = float(state["prior_rad"])
            prior_var = float(state["prior_var_rad2"])
            sums = HeadingSums.from_list(state["sums"])
            last = state["last"]
            cache = None
            if last is not None:
                n, rep = int(last[0]), last[1]
                cache = (n, None if rep is None else HeadingReport(float(rep[0]), float(rep[1])))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ValueError(f"batch-gn: malformed state ({exc})") from None
        self.prior_rad, self.prior_var_rad2, self.sums, self._cache = prior, prior_var, sums, cache
