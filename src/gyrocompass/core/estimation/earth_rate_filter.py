"""The Earth-rate experiment's Kalman filter (section 4.1 and fig. 5 of Iozan et al. 2012).

Dwell means at known headings ``psi_k`` (N, E, S, W, ...) are modelled
``z_k = W cos(psi_k) + b_k + v_k`` with ``W = Omega_e cos(lat)`` the observable Earth rate (the
unknown), ``b_k`` the bias as a random walk and ``v_k`` white noise.  Both variances come from
the sensor's Allan variance at the dwell ``T``: adjacent dwell means differ by
``2 AVAR(T) = q_b + 2 r``, split as ``r = N^2 / T`` (white) and ``q_b = 2 AVAR(T) - 2 r`` (the
correlated rest, carried by the walk).
"""

from __future__ import annotations

import math

import numpy as np

from gyrocompass.core.conventions import RAD_PER_DEG
from gyrocompass.core.estimation.kalman import kalman_update
from gyrocompass.core.estimation.noise_model import NoiseModel


class EarthRateKF:
    """Linear KF on ``[W, b]`` (rad/s).

    Parameters
    ----------
    r_rad2_s2 : float
        White-noise variance of one dwell mean, (rad/s)^2 (> 0).
    q_bias_rad2_s2 : float
        Variance of the bias walk between dwells, (rad/s)^2 (>= 0).
    w0_rad_s, w0_var_rad2_s2 : float
        Prior on the observable Earth rate and its variance.
    b0_var_rad2_s2 : float
        Prior variance of the bias.
    """

    def __init__(self, r_rad2_s2: float, q_bias_rad2_s2: float, *, w0_rad_s: float = 0.0,
                 w0_var_rad2_s2: float = 1e-6, b0_var_rad2_s2: float = 1.0) -> None:
        if not (r_rad2_s2 > 0 and q_bias_rad2_s2 >= 0):
            raise ValueError(f"the Earth-rate filter needs r > 0 and q >= 0 (got {r_rad2_s2}, {q_bias_rad2_s2})")
        self.r_rad2_s2 = float(r_rad2_s2)
        self.q_bias_rad2_s2 = float(q_bias_rad2_s2)
        self.x = np.array([w0_rad_s, 0.0])
        self.P = np.diag([w0_var_rad2_s2, b0_var_rad2_s2])
        self._started = False

    def update(self, z_rad_s: float, heading_rad: float) -> float:
        """Fuse one dwell mean taken at a known heading; returns the update's NIS."""
        if self._started:
            self.P = self.P + np.diag([0.0, self.q_bias_rad2_s2])
        self._started = True
        H = np.array([[math.cos(heading_rad), 1.0]])
        up = kalman_update(self.x, self.P, [z_rad_s], H @ self.x, H, [[self.r_rad2_s2]])
        self.x, self.P = up.x, up.P
        return up.nis

    @property
    def earth_rate_rad_s(self) -> float:
        """Estimated ``Omega_e cos(lat)``, rad/s."""
        return float(self.x[0])

    @property
    def earth_rate_sd_rad_s(self) -> float:
        """Its standard deviation, rad/s."""
        return math.sqrt(max(self.P[0, 0], 0.0))

    def state_dict(self) -> dict:
        """The filter state as plain numbers (for checkpoints)."""
        return {"x": self.x.tolist(), "P": self.P.tolist(), "started": self._started}

    def load_state_dict(self, state: dict) -> None:
        """Continue from :meth:`state_dict`; ValueError when malformed."""
        try:
            x = np.array(state["x"], dtype=float)
            P = np.array(state["P"], dtype=float)
            started = state["started"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"Earth-rate filter: malformed state ({exc})") from None
        if x.shape != (2,) or P.shape != (2, 2) or not isinstance(started, bool):
            raise ValueError("Earth-rate filter: malformed state (x must be 2 numbers, P 2 x 2)")
        self.x, self.P, self._started = x, P, started


def earth_rate_tuning(model: NoiseModel, dwell_s: float) -> tuple[float, float]:
    """``(r, q_b)`` for dwells of ``dwell_s``: the white part of a dwell mean, and the rest of the
    Allan variance, ``2 AVAR(T) - 2 r``, carried by the bias walk."""
    r = max(float(model.white_mean_var_deg2_s2(dwell_s)) * RAD_PER_DEG**2, 1e-30)
    q = max(2.0 * model.avar_rad2_s2(dwell_s) - 2.0 * r, 0.0)
    return r, q


def earth_rate_filter(r_rad2_s2: float, q_bias_rad2_s2: float) -> EarthRateKF:
    """The filter before its first dwell: the Earth rate within 0.01 deg/s, the bias within 10 deg/s."""
    return EarthRateKF(r_rad2_s2, q_bias_rad2_s2, w0_var_rad2_s2=(0.01 * RAD_PER_DEG) ** 2,
                       b0_var_rad2_s2=(10 * RAD_PER_DEG) ** 2)
