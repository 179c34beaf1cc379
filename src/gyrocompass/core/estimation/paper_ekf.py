"""The EKF of Iozan et al. 2012 (eqs. 4-6), named ``paper-ekf``.

State (eq. 4): ``x = [psi, delta_b]``: ``psi`` the heading of the sensing axis during the
omega_plus dwell of the next pair (rad, clockwise from north), ``delta_b`` the bias
half-difference left in eq. (3) (rad/s).

Propagation (eq. 5): ``x_k = x_{k-1} + [gamma_k, 0] + q_k``, with ``gamma_k`` the commanded
rotation since the last pair and ``q_k ~ N(0, diag(q_psi, q_db))``.

Measurements (eq. 6), as this project reads them:

- ``z_1 = delta_omega`` of eq. (3), modelled ``A cos(psi) + delta_b``, ``A = Omega_e cos(lat)``;
- ``z_2 = (T_plus - T_minus) / 2``, half the difference of the pair's mean temperatures (degC),
  modelled ``theta delta_b``: a bias that follows temperature with sensitivity ``k_T``
  (rad/s per degC) changes by ``delta_b = k_T z_2`` over the pair, so ``theta = 1 / k_T`` in
  degC per rad/s.

Their Jacobian is eq. (6), ``H = [[-A sin(psi), 1], [0, theta]]``.  Without a temperature
sensitivity (``theta`` None) the second row is dropped and ``delta_b`` stays at zero with zero
variance: the bias change over a pair is then all in ``R`` (see
:attr:`~.noise_model.FilterTuning.delta_b_prior_var_rad2_s2`).

At ``psi = 0`` (or 180 deg) the first row carries no heading information and ``H`` is singular
(section 4.2): the update then leaves ``psi``'s variance as it is instead of failing, and the
Riccati steady state (:mod:`.bounds`) reports that no solution exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gyrocompass.core.conventions import wrap_rad_pi
from gyrocompass.core.estimation.heading import HeadingEstimator, HeadingReport
from gyrocompass.core.estimation.kalman import kalman_update
from gyrocompass.core.estimation.measurements import DifferencedRate
from gyrocompass.core.estimation.noise_model import FilterTuning


@dataclass(frozen=True)
class EKFStep:
    """What one update did: the state after it, the rate innovation and the NIS."""

    psi_rad: float
    delta_b_rad_s: float
    innovation_rad_s: float
    nis: float


class PaperEKF:
    """The filter of eqs. (4)-(6); see the module notes.  All quantities in radians and rad/s.

    Parameters
    ----------
    tuning : FilterTuning
        Q, R, the temperature coefficient and the observable Earth rate.
    psi_rad : float
        Initial heading of the sensing axis, rad.
    psi_var_rad2 : float
        Its variance, rad^2 (> 0).
    delta_b_var_rad2_s2 : float, optional
        Initial variance of ``delta_b``; by default
        :attr:`~.noise_model.FilterTuning.delta_b_prior_var_rad2_s2`.
    delta_b_rad_s : float
        Initial ``delta_b``.
    """

    def __init__(self, tuning: FilterTuning, *, psi_rad: float, psi_var_rad2: float,
                 delta_b_var_rad2_s2: float | None = None, delta_b_rad_s: float = 0.0) -> None:
        if not (math.isfinite(psi_rad) and psi_var_rad2 > 0):
            raise ValueError(f"initial heading {psi_rad} rad with variance {psi_var_rad2} rad^2 is not usable")
        self.tuning = tuning
        db_var = tuning.delta_b_prior_var_rad2_s2 if delta_b_var_rad2_s2 is None else delta_b_var_rad2_s2
        self.x = np.array([psi_rad, delta_b_rad_s], dtype=float)
        self.P = np.diag([psi_var_rad2, db_var]).astype(float)

    # eq. (5)
    def predict(self, gamma_rad: float) -> None:
        """Propagate over a known rotation ``gamma_rad`` of the stage (eq. 5)."""
        self.x[0] += gamma_rad
        self.P = self.P + self.tuning.process_noise

    def jacobian(self, psi_rad: float | None = None) -> np.ndarray:
        """Eq. (6) at ``psi`` (the current estimate by default); one row without temperature."""
        psi = self.x[0] if psi_rad is None else psi_rad
        x = np.array([[psi, self.x[1]]])
        return measurement_model(self.tuning, x, self.tuning.theta_c_per_rad_s is not None)[1][0]

    def uses_temperature(self, delta_temp_c: float | None) -> bool:
        """Whether an update with this temperature difference uses eq. (6)'s second row."""
        return (self.tuning.theta_c_per_rad_s is not None and delta_temp_c is not None
                and math.isfinite(delta_temp_c))

    def update(self, delta_omega_rad_s: float, delta_temp_c: float | None = None) -> EKFStep:
        """Fuse one differenced rate (eq. 3) and its temperature difference into the state.

        Raises
        ------
        ValueError
            If the differenced rate is not finite.
        """
        if not math.isfinite(delta_omega_rad_s):
            raise ValueError(f"delta_omega={delta_omega_rad_s} rad/s is not finite")
        tun = self.tuning
        use_temp = self.uses_temperature(delta_temp_c)
        h, H = measurement_model(tun, self.x[None], use_temp)
        z = [delta_omega_rad_s, delta_temp_c] if use_temp else [delta_omega_rad_s]
        up = kalman_update(self.x, self.P, z, h[0], H[0], tun.measurement_noise(use_temp))
        self.x, self.P = up.x, up.P
        return EKFStep(float(self.x[0]), float(self.x[1]), float(up.innovation[0]), up.nis)


def measurement_model(tuning: FilterTuning, x: np.ndarray, use_temp: bool) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (6) for states ``x`` (runs x 2: ``psi``, ``delta_b``; a filter is a batch of one): the
    measurements they predict, the differenced rate ``A cos(psi) + delta_b`` and, with the
    temperature row, ``theta delta_b`` (runs x m), and their Jacobian (runs x m x 2)."""
    a = tuning.amplitude_rad_s
    psi, db = x[:, 0], x[:, 1]
    m = 2 if use_temp else 1
    h = np.empty((x.shape[0], m))
    H = np.zeros((x.shape[0], m, 2))
    h[:, 0] = a * np.cos(psi) + db
    H[:, 0, 0], H[:, 0, 1] = -a * np.sin(psi), 1.0
    if use_temp:
        theta = tuning.theta_c_per_rad_s
        assert theta is not None
        h[:, 1] = theta * db
        H[:, 1, 1] = theta
    return h, H


class PaperEKFEstimator(HeadingEstimator):
    """``paper-ekf``: the paper's EKF behind the estimator interface.

    The state's ``psi`` is the heading of the sensing axis at the stage angle of the last
    rotation; the reported heading is that of the stage zero, ``psi`` minus that angle.
    """

    name = "paper-ekf"

    def __init__(self, tuning: FilterTuning, **context: Any) -> None:
        super().__init__(tuning, **context)
        self.ekf: PaperEKF | None = None
        self.stage_angle_rad = 0.0
        self._nis: list[float] = []

    def start(self, heading_of_zero_rad: float, var_rad2: float, stage_angle_rad: float) -> None:
        """Start from the prior on the stage zero, the stage at ``stage_angle_rad``."""
        self.ekf = PaperEKF(self.tuning, psi_rad=heading_of_zero_rad + stage_angle_rad, psi_var_rad2=var_rad2)
        self.stage_angle_rad = stage_angle_rad
        self._nis = []

    def _filter(self) -> PaperEKF:
        if self.ekf is None:
            raise RuntimeError("paper-ekf: start() was not called")
        return self.ekf

    def predict(self, rotation_rad: float) -> None:
        """Eq. (5) over the stage's rotation."""
        self._filter().predict(rotation_rad)
        self.stage_angle_rad += rotation_rad

    def update(self, pair: DifferencedRate) -> None:
        """Eq. (6) update with the pair's differenced rate and temperature difference."""
        self._nis.append(self._filter().update(pair.delta_omega_rad_s, pair.delta_temp_c).nis)

    def estimate(self) -> HeadingReport | None:
        """The heading of the stage zero and the filter's variance of it."""
        ekf = self._filter()
        return HeadingReport(float(wrap_rad_pi(ekf.x[0] - self.stage_angle_rad)), float(max(ekf.P[0, 0], 0.0)))

    def axis_heading_rad(self, stage_angle_rad: float) -> float:
        """The filter's own ``psi`` (the axis at its last rotation), moved to ``stage_angle_rad``."""
        return float(self._filter().x[0]) + (stage_angle_rad - self.stage_angle_rad)

    def nis(self) -> list[float]:
        """One NIS per update (the filter's own list: read only)."""
        return self._nis

    def nis_dof(self) -> int:
        """2 with the temperature row of eq. (6), else 1."""
        return 1 if self.tuning.theta_c_per_rad_s is None else 2

    def state_dict(self) -> dict[str, Any]:
        """``x``, ``P``, the stage angle and the NIS so far."""
        ekf = self._filter()
        return {"x": ekf.x.tolist(), "P": ekf.P.tolist(), "stage_angle_rad": self.stage_angle_rad,
                "nis": list(self._nis)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`."""
        try:
            x = np.array(state["x"], dtype=float)
            P = np.array(state["P"], dtype=float)
            angle = float(state["stage_angle_rad"])
            nis = [float(v) for v in state["nis"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"paper-ekf: malformed state ({exc})") from None
        if x.shape != (2,) or P.shape != (2, 2) or not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            raise ValueError("paper-ekf: malformed state (x must be 2 finite numbers, P 2 x 2)")
        ekf = PaperEKF(self.tuning, psi_rad=float(x[0]), psi_var_rad2=1.0)
        ekf.x, ekf.P = x, P
        self.ekf, self.stage_angle_rad, self._nis = ekf, angle, nis
