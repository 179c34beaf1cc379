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
from gyrocompass.core.physics.gyro_model import GyroSpec, analytic_avar, flicker_components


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
        taus, sds = flicker_components(spec)
        if spec.gm_bias_sd_deg_s > 0:
            taus = np.append(taus, spec.gm_bias_tau_s)
            sds = np.append(sds, spec.gm_bias_sd_deg_s)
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


class DwellCovarianceRows:
    """The covariance of each new dwell's mean with every earlier one's, a row at a time, in
    ``O(n K)`` numbers per dwell (K Gauss-Markov terms): what a fit that grows dwell by dwell needs.

    The Gauss-Markov part of :meth:`NoiseModel.dwell_mean_covariance_rad2_s2` between an earlier
    dwell ``a`` and a later ``b`` factorises, ``s^2 tau^2 (1 - e^{-Ta/tau}) (1 - e^{-Tb/tau})
    e^{-(sb - ea)/tau} / (Ta Tb)``: each earlier dwell keeps one number per term, decayed as time
    goes on; the random walk's part is ``K^2 (sa - s0 + Ta/2)``.  Dwells come in time order and
    never overlap.  Values in (rad/s)^2; a row equals the matrix's (tested).

    It keeps ``runs`` runs at once (a campaign's batch, :mod:`gyrocompass.campaigns.batched`):
    :meth:`add_batch` takes every run's next dwell; :meth:`add` is the one run of a batch of one.
    """

    def __init__(self, model: NoiseModel, runs: int = 1) -> None:
        spec = model.spec
        taus, sds = flicker_components(spec)
        if spec.gm_bias_sd_deg_s > 0:
            taus, sds = np.append(taus, spec.gm_bias_tau_s), np.append(sds, spec.gm_bias_sd_deg_s)
        self.model = model
        self.tau = np.asarray(taus, dtype=float)
        self.var = np.asarray(sds, dtype=float) ** 2
        self.k2 = spec.rrw_deg_s_rts**2
        self._V = np.zeros((runs, 16, self.tau.size))  # per run, earlier dwell and term, decayed to _t_ref
        self._walk = np.zeros((runs, 16))
        self._n = 0
        self._t_ref = np.zeros(runs)
        self._s0 = np.zeros(runs)
        self._per_length: dict[float, tuple] = {}
        self._per_gap: dict[float, np.ndarray] = {}

    def _shape(self, T: float) -> tuple:
        """What depends on a dwell's length alone (a run's dwells mostly share one): the terms'
        averaging shape, their decay over the dwell, the variance of one mean, the new dwell's
        own numbers."""
        per_T = self._per_length.get(T)
        if per_T is None:
            r = self.tau / T
            decay = np.exp(-T / self.tau)
            shape = (1.0 - decay) / T
            gm = float(np.sum(self.var * 2.0 * r * (1.0 - r * (1.0 - decay))))
            per_T = self._per_length[T] = (shape, decay, float(self.model.white_mean_var_deg2_s2(T)) + gm,
                                           self.var * self.tau * self.tau * shape)
        return per_T

    def add(self, start_s: float, duration_s: float) -> tuple[np.ndarray, float]:
        """The new dwell's covariances with the earlier ones, and its variance, (rad/s)^2 (one run)."""
        row, variance = self.add_batch(np.array([float(start_s)]), np.array([float(duration_s)]))
        return row[0], float(variance[0])

    def add_batch(self, start_s: np.ndarray, duration_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every run's next dwell: its covariances with the run's earlier ones (runs x n) and its
        variance (runs), (rad/s)^2."""
        n = self._n
        start = np.asarray(start_s, dtype=float)
        T = np.asarray(duration_s, dtype=float)
        if n == 0:
            self._s0 = start.copy()
        one = T.size == 1
        if one or np.all(T == T[0]):
            shape, decay, own, fresh = self._shape(float(T[0]))
        else:  # dwells of different lengths in one batch (by a sample): each length's numbers
            lengths, which = np.unique(T, return_inverse=True)
            parts = [self._shape(float(t)) for t in lengths]
            shape, decay = np.array([p[0] for p in parts])[which], np.array([p[1] for p in parts])[which]
            own, fresh = np.array([p[2] for p in parts])[which], np.array([p[3] for p in parts])[which]
        if n:
            gap = start - self._t_ref
            if one or np.all(gap == gap[0]):
                g = float(gap[0])
                to_start = self._per_gap.get(g)
                if to_start is None:
                    to_start = self._per_gap[g] = np.exp(-g / self.tau)
                    if len(self._per_gap) > 256:
                        self._per_gap.clear()
            else:
                to_start = np.exp(-gap[:, None] / self.tau)
            V = self._V[:, :n]
            # decayed to the new dwell's start, averaged over it; then decayed to its end
            if shape.ndim == 1 and to_start.ndim == 1:
                row = V @ (to_start * shape)
                V *= to_start * decay
            else:
                to_start = to_start.reshape(-1, self.tau.size)
                row = (V @ (to_start * shape)[:, :, None])[:, :, 0]
                V *= (to_start * decay)[:, None, :]
            if self.k2:
                row += self.k2 * self._walk[:, :n]
            row *= RAD_PER_DEG**2
        else:
            row = np.zeros((start.size, 0))
        variance = (own + self.k2 * (start - self._s0 + T / 3.0)) * RAD_PER_DEG**2
        if n == self._V.shape[1]:
            self._V = np.concatenate([self._V, np.zeros_like(self._V)], axis=1)
            self._walk = np.concatenate([self._walk, np.zeros_like(self._walk)], axis=1)
        self._V[:, n] = fresh
        self._walk[:, n] = start - self._s0 + T / 2.0
        self._t_ref = start + T
        self._n = n + 1
        return row, variance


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
