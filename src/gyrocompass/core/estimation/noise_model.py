"""The sensor's noise as the estimators need it: Allan variance at a dwell, covariance of dwell
means, and the Q and R of the filters, all derived from the gyro model (no hand-tuned constants).

A noise model is built from a :class:`~gyrocompass.core.physics.gyro_model.GyroSpec` (a preset, a user's
file, or the terms fitted by ``gyrocompass allan``), optionally with a measured Allan curve that
then takes precedence for the Allan variance at a dwell.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from gyrocompass.core.conventions import RAD_PER_DEG
from gyrocompass.core.physics.gyro_model import GyroSpec, analytic_avar, markov_terms


@dataclass(frozen=True)
class NoiseModel:
    """Gyro noise in deg/s units, with an optional measured Allan curve (taus_s, adev_deg_s)."""

    spec: GyroSpec
    measured_taus_s: tuple[float, ...] = ()
    measured_adev_deg_s: tuple[float, ...] = ()

    @functools.lru_cache(maxsize=256)  # noqa: B019 (frozen and hashable; campaigns ask the same taus)
    def avar_deg2_s2(self, tau_s: float) -> float:
        """Allan variance at ``tau_s``, (deg/s)^2: measured (log-log interpolated) or modelled."""
        if self.measured_taus_s:
            t = np.log(np.asarray(self.measured_taus_s))
            a = np.log(np.asarray(self.measured_adev_deg_s))
            lt = math.log(tau_s)
            if t[0] <= lt <= t[-1]:
                return float(np.exp(np.interp(lt, t, a))) ** 2
        return float(analytic_avar(self.spec, tau_s))

    def avar_rad2_s2(self, tau_s: float) -> float:
        """Allan variance at ``tau_s``, (rad/s)^2."""
        return self.avar_deg2_s2(tau_s) * RAD_PER_DEG**2

    def white_mean_var_deg2_s2(self, dwell_s):
        """Variance of a dwell mean from the white part alone (ARW and dithered quantisation), (deg/s)^2."""
        spec = self.spec
        T = np.asarray(dwell_s, dtype=float)
        return spec.arw_deg_rts**2 / T + spec.quantization_deg_s**2 / 12.0 / (T * spec.sample_rate_hz)

    def differenced_rate_var_rad2_s2(self, dwell_s: float) -> float:
        """Variance of eq. (3) from adjacent dwells: ``var((w+ - w-)/2) = AVAR(T) / 2``."""
        return 0.5 * self.avar_rad2_s2(dwell_s)

    def dwell_mean_covariance_rad2_s2(self, starts_s, durations_s) -> np.ndarray:
        """Covariance of the dwell means of the model's random processes, (rad/s)^2.

        White noise (and dithered quantisation) on the diagonal; the flicker's Gauss-Markov terms
        and the Gauss-Markov bias wander through their exponential kernel averaged over both
        intervals; the rate random walk as a Brownian motion from the first dwell's start.
        Dwells do not overlap.
        """
        s = np.asarray(starts_s, dtype=float)
        T = np.asarray(durations_s, dtype=float)
        return self._covariance(s[:, None], T[:, None], s[None, :], T[None, :], np.eye(s.size, dtype=bool), s.min())

    @property
    def correlated(self) -> bool:
        """Whether any of the model's processes correlates one dwell mean with another (flicker,
        a Gauss-Markov bias, the rate random walk); without, the covariance is diagonal."""
        return bool(len(markov_terms(self.spec)[0])) or self.spec.rrw_deg_s_rts > 0

    def dwell_mean_variances_rad2_s2(self, starts_s, durations_s) -> np.ndarray:
        """The diagonal of :meth:`dwell_mean_covariance_rad2_s2` alone, (rad/s)^2."""
        s = np.asarray(starts_s, dtype=float)
        T = np.asarray(durations_s, dtype=float)
        return self._covariance(s, T, s, T, np.ones(s.size, dtype=bool), s.min())

    def dwell_mean_cross_covariance_rad2_s2(self, starts_s, durations_s, start_s: float, duration_s: float,
                                            origin_s: float) -> tuple[np.ndarray, float]:
        """The covariances of one more dwell's mean with earlier dwells' means, and its variance,
        (rad/s)^2: a row of :meth:`dwell_mean_covariance_rad2_s2` (the random walk counted from
        ``origin_s``, the first dwell's start), so a growing fit adds a dwell at a time."""
        s = np.append(np.asarray(starts_s, dtype=float), start_s)
        T = np.append(np.asarray(durations_s, dtype=float), duration_s)
        same = np.zeros(s.size, dtype=bool)
        same[-1] = True
        row = self._covariance(s, T, np.full(s.size, float(start_s)), np.full(s.size, float(duration_s)), same,
                               float(origin_s))
        return row[:-1], float(row[-1])

    def _covariance(self, sa, Ta, sb, Tb, same, t0: float) -> np.ndarray:
        """Covariance of the means over intervals ``[sa, sa + Ta]`` and ``[sb, sb + Tb]`` (broadcast);
        ``same`` marks the pairs that are one interval.  The one home of the formulas."""
        spec = self.spec
        cov = np.where(same, self.white_mean_var_deg2_s2(Ta), 0.0)
        taus, sds = markov_terms(spec)
        # the gap between two non-overlapping intervals, whichever comes first
        gap = np.maximum(np.maximum(sb - (sa + Ta), sa - (sb + Tb)), 0.0)
        for tau, sd in zip(taus, sds):
            var = sd * sd
            # the exponential kernel averaged over both intervals factorises: each interval's own
            # shape tau (1 - e^{-T/tau}) / T (computed per interval), times the decay over the gap
            decay_a, decay_b = np.exp(-Ta / tau), np.exp(-Tb / tau)
            off = var * (tau * (1.0 - decay_a) / Ta) * (tau * (1.0 - decay_b) / Tb) * np.exp(-gap / tau)
            diag = var * (2.0 * tau / Ta) * (1.0 - (tau / Ta) * (1.0 - decay_a))
            cov = cov + np.where(same, diag, off)
        k2 = spec.rrw_deg_s_rts**2
        if k2 > 0:
            first_is_a = sa <= sb
            off = k2 * (np.where(first_is_a, sa, sb) - t0 + np.where(first_is_a, Ta, Tb) / 2.0)
            diag = k2 * (sa - t0 + Ta / 3.0)
            cov = cov + np.where(same, diag, off)
        return cov * RAD_PER_DEG**2


@dataclass(frozen=True)
class FilterTuning:
    """Q and R of the paper's EKF for one cycle (two dwells and two moves), radians inside.

    ``theta_c_per_rad_s`` is eq. (6)'s temperature coefficient as this project reads it: the
    half temperature difference of a pair (degC) per unit of the bias half-difference delta_b
    (rad/s), i.e. the reciprocal of the gyro's bias temperature sensitivity.  It is None when the
    sensor has no temperature sensitivity, and the filter then runs without the temperature row.
    """

    r_rate_rad2_s2: float
    r_temp_c2: float
    q_psi_rad2: float
    q_db_rad2_s2: float
    theta_c_per_rad_s: float | None
    amplitude_rad_s: float

    @property
    def delta_b_prior_var_rad2_s2(self) -> float:
        """Prior variance of ``delta_b``: the part of a pair's bias change that temperature explains.

        With a temperature sensitivity it starts as loose as one differenced rate (the temperature
        row pins it at the first pair); without one it is zero: the whole bias change over a pair
        is then already in ``R_rate`` (``AVAR(T) / 2``), and a ``delta_b`` state that nothing
        observes would only hold the heading at the prior's uncertainty.
        """
        return self.r_rate_rad2_s2 if self.theta_c_per_rad_s is not None else 0.0

    @functools.cached_property
    def process_noise(self) -> np.ndarray:
        """Q of eq. (5) per cycle, over ``[psi, delta_b]`` (read only)."""
        q = np.diag([self.q_psi_rad2, self.q_db_rad2_s2])
        q.flags.writeable = False
        return q

    def measurement_noise(self, with_temperature: bool) -> np.ndarray:
        """R of eq. (6): the differenced rate's, and the temperature difference's when it is used (read only)."""
        return self._r_with_temperature if with_temperature else self._r_rate

    @functools.cached_property
    def _r_with_temperature(self) -> np.ndarray:
        r = np.diag([self.r_rate_rad2_s2, self.r_temp_c2])
        r.flags.writeable = False
        return r

    @functools.cached_property
    def _r_rate(self) -> np.ndarray:
        r = np.diag([self.r_rate_rad2_s2])
        r.flags.writeable = False
        return r


def paper_ekf_tuning(
    model: NoiseModel,
    *,
    latitude_rad: float,
    dwell_s: float,
    stage_position_sd_deg: float,
    moves_per_cycle: int = 2,
) -> FilterTuning:
    """Derive the paper's EKF noise (eqs. 5-6) from the sensor's noise model.

    - ``R_rate = AVAR(T) / 2``, the variance of eq. (3) for adjacent dwells of length ``T``;
    - ``R_temp = sigma_T^2 / (2 n_T)``: half the difference of two means of ``n_T`` readings;
    - ``q_psi``: the stage's random positioning error, ``moves_per_cycle * sd^2``;
    - ``q_db``: the temperature-driven bias half-difference wanders as the temperature reading it
      is inferred from, ``k_T^2 sigma_T^2 / n_T`` per cycle.
    """
    spec = model.spec
    if not (dwell_s > 0 and math.isfinite(dwell_s)):
        raise ValueError(f"dwell_s={dwell_s} must be > 0 s")
    from gyrocompass.core.physics.earth import horizontal_earth_rate_rad_s

    n_t = max(1.0, dwell_s * spec.temperature_rate_hz)
    sig_t2 = spec.temperature_noise_c**2 + spec.temperature_resolution_c**2 / 12.0
    k_t = spec.temp_coeff_deg_s_per_c * RAD_PER_DEG  # rad/s per degC
    theta = (1.0 / k_t) if k_t != 0.0 else None
    return FilterTuning(
        r_rate_rad2_s2=model.differenced_rate_var_rad2_s2(dwell_s),
        r_temp_c2=max(sig_t2 / (2.0 * n_t), 1e-12),
        q_psi_rad2=moves_per_cycle * (stage_position_sd_deg * RAD_PER_DEG) ** 2,
        q_db_rad2_s2=(k_t**2) * sig_t2 / n_t,
        theta_c_per_rad_s=theta,
        amplitude_rad_s=float(horizontal_earth_rate_rad_s(latitude_rad)),
    )
