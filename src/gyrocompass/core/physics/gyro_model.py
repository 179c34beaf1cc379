"""The gyro error model and the thermal environment, in physical units.

A leveled single-axis gyro on a rotary stage outputs (conventions of
:mod:`gyrocompass.core.conventions`)

``omega_out = Q_range( Q_lsb( LP_bandwidth( SF(omega_in) + w ) + b(t) ) )``

- ``omega_in``: the true rate about the sensing axis: Earth rate at the current heading (eq. 2a
  of Iozan et al. 2012), the vertical Earth rate picked up through the axis' tilt, and the stage's
  own rotation rate while it turns (a tilted axis sees that only through ``cos(tilt)``);
- ``SF``: scale factor ``1 + e`` with different ``e`` for positive and negative rates, plus a
  quadratic nonlinearity in ppm of full scale; the stage's rotation about the vertical reaches a
  horizontal sensing axis only through its elevation and the cross-axis sensitivity;
- ``w``: white rate noise of density ``N`` (angle random walk), low-passed with the rest by the
  sensor bandwidth (one or two first-order sections at ``f_c``);
- ``b(t)``: bias: a fixed part, a turn-on part drawn at each power-on, flicker (1/f) noise of
  bias instability ``B``, rate random walk ``K``, rate ramp ``R``, a temperature term
  ``theta (T - T_ref)``, an optional first-order Gauss-Markov term (a correlated bias wander, as
  real MEMS show between their white and flicker regions) and the g-sensitivity times the specific force along the tilted axis (what an
  accelerometer along it reads: ``+sin e`` g at an elevation ``e``);
- ``Q_lsb``: quantisation to the output step; the noise dithers it, so long means stay unbiased
  (section 3.1 of the paper); ``Q_range``: saturation at the range.

The flicker noise is a sum of first-order Gauss-Markov processes with time constants spaced a
third of a decade apart over the flicker band, with equal variances, which makes the Allan
deviation flat to 5 % at ``0.664 B`` over the band's interior (the edges roll off) (IEEE Std 952 model terms; see
:func:`flicker_components`).  Below the band's lower edge, where white noise dominates by a
factor of ten or more, no flicker is generated.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field

from typing import Any

import numpy as np

from gyrocompass.core.allan.noise_terms import FLICKER_FLOOR_FACTOR
from gyrocompass.core.support.validation import Limit, check_fields
from gyrocompass.core.conventions import (
    SECONDS_PER_HOUR,
    deg_h_rth_to_deg_s_rts,
    deg_h_to_deg_s,
    deg_rth_to_deg_rts,
)

#: Flicker components per decade of time constant.
FLICKER_PER_DECADE = 3


#: The most a sensor may be sampled above its bandwidth (the presets: 2 to 87 times).
MAX_OVERSAMPLING = 1e4

_GYRO_LIMITS: dict[str, Limit] = {
    "arw_deg_rth": Limit(0.0, 100.0, "deg/sqrt(h)"),
    "bias_instability_deg_h": Limit(0.0, 1e4, "deg/h"),
    "rrw_deg_h_rth": Limit(0.0, 1e5, "deg/h/sqrt(h)"),
    "rate_ramp_deg_h2": Limit(0.0, 1e6, "deg/h^2"),
    "flicker_tau_max_s": Limit(1.0, 1e8, "s"),
    "gm_bias_sd_deg_s": Limit(0.0, 10.0, "deg/s"),
    "gm_bias_tau_s": Limit(0.0, 1e7, "s", lo_open=True),
    "filter_order": Limit(1, 2, "(1 or 2)"),
    "bias_deg_s": Limit(-1e3, 1e3, "deg/s"),
    "turn_on_bias_sd_deg_s": Limit(0.0, 1e2, "deg/s"),
    "temp_coeff_deg_s_per_c": Limit(-1.0, 1.0, "deg/s/degC"),
    "temp_ref_c": Limit(-60.0, 150.0, "degC"),
    "bandwidth_hz": Limit(0.0, 1e5, "Hz", lo_open=True),
    "sample_rate_hz": Limit(0.0, 1e5, "Hz", lo_open=True),
    "quantization_deg_s": Limit(0.0, 10.0, "deg/s"),
    # a range must hold the Earth's rate (0.0042 deg/s) at least twice over: below, no sample could
    "range_deg_s": Limit(0.01, 1e5, "deg/s"),
    "scale_factor_error_ppm": Limit(-1e5, 1e5, "ppm"),
    "scale_factor_asymmetry_ppm": Limit(-1e5, 1e5, "ppm"),
    "nonlinearity_ppm_fs": Limit(-1e5, 1e5, "ppm of full scale"),
    "g_sensitivity_deg_s_per_g": Limit(-10.0, 10.0, "deg/s/g"),
    "cross_axis_sensitivity": Limit(-0.2, 0.2, "fraction"),
    "temperature_rate_hz": Limit(0.0, 1e4, "Hz", lo_open=True),
    "temperature_noise_c": Limit(0.0, 10.0, "degC"),
    "temperature_resolution_c": Limit(0.0, 10.0, "degC"),
}


@dataclass(frozen=True)
class GyroSpec:
    """A gyro's error model (see the module notes).  Every field carries its unit."""

    name: str
    arw_deg_rth: float
    bias_instability_deg_h: float
    rrw_deg_h_rth: float = 0.0
    rate_ramp_deg_h2: float = 0.0
    flicker_tau_max_s: float = 1e5
    gm_bias_sd_deg_s: float = 0.0
    gm_bias_tau_s: float = 100.0
    bias_deg_s: float = 0.0
    turn_on_bias_sd_deg_s: float = 0.0
    temp_coeff_deg_s_per_c: float = 0.0
    temp_ref_c: float = 25.0
    bandwidth_hz: float = 50.0
    filter_order: int = 1
    sample_rate_hz: float = 1000.0
    quantization_deg_s: float = 0.0
    range_deg_s: float = 300.0
    scale_factor_error_ppm: float = 0.0
    scale_factor_asymmetry_ppm: float = 0.0
    nonlinearity_ppm_fs: float = 0.0
    g_sensitivity_deg_s_per_g: float = 0.0
    cross_axis_sensitivity: float = 0.0
    temperature_rate_hz: float = 2.0
    temperature_noise_c: float = 0.1
    temperature_resolution_c: float = 0.0
    description: str = ""
    sources: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        owner = f"sensor {self.name!r}"
        check_fields(self, _GYRO_LIMITS, owner)
        if self.filter_order not in (1.0, 2.0):
            raise ValueError(f"{owner}: filter_order={self.filter_order:g} must be 1 or 2 (first-order sections)")
        object.__setattr__(self, "filter_order", int(self.filter_order))
        if self.sample_rate_hz < 2.0 * self.bandwidth_hz * 0.999:
            raise ValueError(
                f"{owner}: sample_rate_hz={self.sample_rate_hz:g} Hz is below twice the bandwidth_hz="
                f"{self.bandwidth_hz:g} Hz: the samples would alias the sensor noise"
            )
        if self.sample_rate_hz > MAX_OVERSAMPLING * self.bandwidth_hz:
            # (the low-pass' impulse response, which the noise model sums, grows as the ratio: at
            # 1e-300 Hz it had no length at all, a division by zero)
            raise ValueError(
                f"{owner}: sample_rate_hz={self.sample_rate_hz:g} Hz is more than {MAX_OVERSAMPLING:g} times the "
                f"bandwidth_hz={self.bandwidth_hz:g} Hz: give the sensor's real bandwidth (a part's is a few Hz and up)"
            )

    # derived quantities, in deg and seconds
    @property
    def arw_deg_rts(self) -> float:
        """Angle random walk, deg/sqrt(s)."""
        return deg_rth_to_deg_rts(self.arw_deg_rth)

    @property
    def flicker_floor_deg_s(self) -> float:
        """The flicker floor of the Allan deviation, ``0.664 B``, deg/s."""
        return FLICKER_FLOOR_FACTOR * deg_h_to_deg_s(self.bias_instability_deg_h)

    @property
    def rrw_deg_s_rts(self) -> float:
        """Rate random walk, deg/s/sqrt(s)."""
        return deg_h_rth_to_deg_s_rts(self.rrw_deg_h_rth)

    @property
    def rate_ramp_deg_s2(self) -> float:
        """Rate ramp, deg/s^2."""
        return self.rate_ramp_deg_h2 / SECONDS_PER_HOUR**2

    @property
    def oversampling(self) -> int:
        """Internal samples per output sample: enough that the internal rate is >= 20 f_c.

        A sensor whose output rate is close to its bandwidth runs its filter faster and averages
        down (its decimation filter); modelling it so keeps the noise density at low frequency,
        and the Allan deviation beyond the filter's time constant, independent of the output rate.
        """
        return max(1, int(math.ceil(20.0 * self.bandwidth_hz / self.sample_rate_hz)))

    @property
    def white_rms_deg_s(self) -> float:
        """RMS of the output noise within the first-order bandwidth: ``N sqrt(pi f_c)``."""
        return self.arw_deg_rts * math.sqrt(math.pi * self.bandwidth_hz)

    @property
    def flicker_tau_min_s(self) -> float:
        """Lower edge of the generated flicker band: where white noise is 10x the floor, / 10.

        Below it the flicker contributes under 1 % of the Allan variance; it is not worth its
        cost.  Never shorter than 20 samples.
        """
        floor = self.flicker_floor_deg_s
        if floor <= 0.0:
            return math.inf
        tau_cross = (self.arw_deg_rts / floor) ** 2 if self.arw_deg_rts > 0 else 0.0
        return max(tau_cross / 100.0, 20.0 / self.sample_rate_hz, 1e-3)

    def with_changes(self, **changes) -> GyroSpec:
        """A copy with some fields changed, checked again."""
        data = asdict(self)
        data.update(changes)
        return GyroSpec(**data)

    def at_rate(self, sample_rate_hz: float, **changes) -> GyroSpec:
        """The same gyro sampled at another rate: below twice its bandwidth the bandwidth is lowered
        to the new Nyquist frequency (as a digital gyro's decimation filter does when set to a
        lower output rate), so that the samples do not alias.  ``changes`` as :meth:`with_changes`."""
        rate = float(sample_rate_hz)
        return self.with_changes(sample_rate_hz=rate, bandwidth_hz=min(self.bandwidth_hz, rate / 2), **changes)

    def as_dict(self) -> dict:
        """The fields as plain JSON values."""
        d = asdict(self)
        d["sources"] = list(self.sources)
        return d

    @staticmethod
    def from_dict(d: dict) -> GyroSpec:
        """The spec that :meth:`as_dict` wrote (a session header keeps it so)."""
        return GyroSpec(**{**d, "sources": tuple(d.get("sources", ()))})


_ENVIRONMENT_LIMITS = {
    "ambient_c": Limit(-60, 150, "degC"),
    "warmup_rise_c": Limit(-50, 50, "degC"),
    "warmup_tau_s": Limit(0, 1e6, "s", lo_open=True),
    "drift_c_per_h": Limit(-10, 10, "degC/h"),
    "daily_amplitude_c": Limit(0, 30, "degC"),
    "gravity_g": Limit(0, 2, "g"),
}


@dataclass(frozen=True)
class EnvironmentSpec:
    """Thermal environment of the rig: warm-up, slow office drift and an optional daily cycle.

    ``T(t) = ambient + warmup_rise (1 - exp(-t / warmup_tau)) + drift t + daily sin(2 pi t / 1 d)``
    The paper saw 25 to 28 degC over 4 h in an office (section 3.2).
    """

    ambient_c: float = 25.0
    warmup_rise_c: float = 2.0
    warmup_tau_s: float = 1800.0
    drift_c_per_h: float = 0.25
    daily_amplitude_c: float = 0.0
    gravity_g: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self, _ENVIRONMENT_LIMITS, "environment")

    def as_dict(self) -> dict:
        """The fields as a plain dict."""
        return asdict(self)

    def mean_temperature_c(self, t1_s, t2_s):
        """The mean of :meth:`temperature_c` over ``[t1_s, t2_s]`` (s, ``t2 >= t1``), in closed form,
        degC; over no time at all (a dwell of one sample) the temperature at ``t1_s`` (floats for
        floats, arrays for arrays: the runs of a batch)."""
        scalar = isinstance(t1_s, float) and isinstance(t2_s, float)
        if scalar and not t2_s > t1_s:
            return float(self.temperature_c(t1_s))
        if not scalar and not np.all(np.asarray(t2_s) > np.asarray(t1_s)):
            t1, t2 = np.asarray(t1_s, dtype=float), np.asarray(t2_s, dtype=float)
            span = t2 > t1
            return np.where(span, self.mean_temperature_c(t1, np.where(span, t2, t1 + 1.0)), self.temperature_c(t1))
        xp: Any = math if scalar else np
        T = t2_s - t1_s
        tau = self.warmup_tau_s
        day = 86400.0
        warm = self.warmup_rise_c * (1.0 - (tau / T) * (xp.exp(-t1_s / tau) - xp.exp(-t2_s / tau)))
        daily = self.daily_amplitude_c * (day / (2.0 * math.pi * T)) * (
            xp.cos(2.0 * math.pi * t1_s / day) - xp.cos(2.0 * math.pi * t2_s / day))
        return self.ambient_c + warm + self.drift_c_per_h * 0.5 * (t1_s + t2_s) / SECONDS_PER_HOUR + daily

    def temperature_c(self, t_s):
        """The environment's temperature at times ``t_s`` (s), degC."""
        t = np.asarray(t_s, dtype=float)
        return (
            self.ambient_c
            + self.warmup_rise_c * (1.0 - np.exp(-t / self.warmup_tau_s))
            + self.drift_c_per_h * t / SECONDS_PER_HOUR
            + self.daily_amplitude_c * np.sin(2.0 * math.pi * t / 86400.0)
        )


# --------------------------------------------------------------------------------------------
# Flicker as a sum of Gauss-Markov processes


def gauss_markov_avar(tau_s, variance, time_constant_s):
    """Allan variance of a first-order Gauss-Markov process of a given variance.

    ``AVAR = (2 s^2 T / tau) [1 - (T / (2 tau)) (3 - 4 e^{-tau/T} + e^{-2 tau/T})]``
    (IEEE Std 952, annex C; small-tau limit ``2 s^2 tau / (3 T)``, large-tau ``2 s^2 T / tau``).
    """
    tau = np.asarray(tau_s, dtype=float)
    x = tau / time_constant_s
    small = x < 1e-4
    xs = np.where(small, 1.0, x)
    full = (2.0 * variance / xs) * (1.0 - (3.0 - 4.0 * np.exp(-xs) + np.exp(-2.0 * xs)) / (2.0 * xs))
    return np.where(small, 2.0 * variance * x / 3.0, full)


@functools.lru_cache(maxsize=64)
def flicker_components(spec: GyroSpec) -> tuple[np.ndarray, np.ndarray]:
    """Time constants (s) and standard deviations (deg/s) of the flicker's Gauss-Markov terms.

    Time constants are spaced ``1/FLICKER_PER_DECADE`` decade apart from half the band's lower
    edge to the upper edge; all variances are equal and scaled so that the summed Allan
    deviation averages ``0.664 B`` over the band (in log tau).
    """
    floor = spec.flicker_floor_deg_s
    lo = spec.flicker_tau_min_s
    hi = spec.flicker_tau_max_s
    if floor <= 0.0 or not math.isfinite(lo) or hi <= lo:
        return np.empty(0), np.empty(0)
    n = int(math.ceil(math.log10(hi / (0.5 * lo)) * FLICKER_PER_DECADE)) + 1
    T = 0.5 * lo * 10.0 ** (np.arange(n) / FLICKER_PER_DECADE)
    taus = np.logspace(math.log10(lo), math.log10(hi), 60)
    unit = sum(gauss_markov_avar(taus, 1.0, t) for t in T)
    scale = floor**2 / float(np.exp(np.mean(np.log(unit))))
    sd = np.full(n, math.sqrt(scale))
    T.flags.writeable = sd.flags.writeable = False  # cached: shared by every caller
    return T, sd


def markov_terms(spec: GyroSpec) -> tuple[np.ndarray, np.ndarray]:
    """Time constants (s) and standard deviations (deg/s) of every Gauss-Markov term of the bias:
    the flicker's components (:func:`flicker_components`), then the Gauss-Markov wander where the
    gyro has one."""
    tau, sd = flicker_components(spec)
    if spec.gm_bias_sd_deg_s > 0:
        tau, sd = np.append(tau, spec.gm_bias_tau_s), np.append(sd, spec.gm_bias_sd_deg_s)
    return tau, sd


def _filter_response(bandwidth_hz: float, sample_rate_hz: float, order: int) -> np.ndarray:
    a = math.exp(-2.0 * math.pi * bandwidth_hz / sample_rate_hz)
    if a < 1e-12:
        return np.ones(1)
    length = int(math.ceil(math.log(1e-13) / math.log(a))) * order + 2
    i = np.arange(length, dtype=float)
    h = (1.0 - a) * a**i
    if order == 2:
        h = (1.0 - a) ** 2 * (i + 1.0) * a**i
    return h


def filtered_white_avar(tau_s, *, arw_deg_rts: float, bandwidth_hz: float, sample_rate_hz: float, order: int = 1):
    """Allan variance of white rate noise through the sensor's low-pass, as sampled.

    The samples are ``y = h * w`` with ``var w = N^2 f_s`` and ``h`` the impulse response of
    ``order`` first-order sections ``(1-a) a^k``, ``a = exp(-2 pi f_c / f_s)``.  With the
    autocovariance ``R(k) = var w sum_i h_i h_{i+k}`` and ``m`` samples per bin,
    ``m^2 AVAR = m R0 + 2 sum_{k<m} (m-k) R(k) - sum_{k<2m} min(k, 2m-k) R(k)``.
    Tends to ``N^2 / tau`` once ``tau >> 1 / f_c`` (the filters have unit gain at DC).
    """
    tau = np.atleast_1d(np.asarray(tau_s, dtype=float))
    m_all = np.maximum(np.round(tau * sample_rate_hz), 1.0)
    h = _filter_response(bandwidth_hz, sample_rate_hz, order)
    var_w = arw_deg_rts**2 * sample_rate_hz
    full = np.correlate(h, h, mode="full")
    R = var_w * full[h.size - 1 :]  # R[0], R[1], ...
    k = np.arange(R.size, dtype=float)
    out = np.empty(m_all.size)
    for idx, m in enumerate(m_all):
        w_var = np.where(k[1:] < m, m - k[1:], 0.0)
        w_cov = np.where(k[1:] < 2 * m, np.minimum(k[1:], 2 * m - k[1:]), 0.0)
        out[idx] = (m * R[0] + np.dot(2.0 * w_var - w_cov, R[1:])) / (m * m)
    return out.reshape(np.shape(tau_s)) if np.ndim(tau_s) else float(out[0])


def analytic_avar(spec: GyroSpec, tau_s, *, include_generated_flicker: bool = True):
    """The model's Allan variance of the output samples, (deg/s)^2, at the given taus.

    Band-limited white noise (:func:`filtered_white_avar`, ``N^2/tau`` for ``tau >> 1/f_c``) +
    quantisation, dithered into white rate noise of variance ``q^2/12`` per sample +
    flicker (the generated Gauss-Markov sum, or the ideal floor ``(0.664 B)^2`` with
    ``include_generated_flicker=False``) + rate random walk ``K^2 tau / 3`` + rate ramp
    ``R^2 tau^2 / 2``.
    """
    tau = np.asarray(tau_s, dtype=float)
    fs = spec.sample_rate_hz
    # bins of m output samples are bins of m * oversampling internal samples
    tau_int = np.maximum(np.round(tau * fs), 1.0) / fs
    out = filtered_white_avar(
        tau_int, arw_deg_rts=spec.arw_deg_rts, bandwidth_hz=spec.bandwidth_hz,
        sample_rate_hz=fs * spec.oversampling, order=spec.filter_order,
    )
    if spec.gm_bias_sd_deg_s > 0:
        out = out + gauss_markov_avar(tau, spec.gm_bias_sd_deg_s**2, spec.gm_bias_tau_s)
    out = out + spec.quantization_deg_s**2 / 12.0 / np.maximum(np.round(tau * fs), 1.0)
    if include_generated_flicker:
        T, sd = flicker_components(spec)
        for t, s in zip(T, sd):
            out = out + gauss_markov_avar(tau, s * s, t)
    else:
        out = out + spec.flicker_floor_deg_s**2
    return out + spec.rrw_deg_s_rts**2 * tau / 3.0 + spec.rate_ramp_deg_s2**2 * tau**2 / 2.0


def analytic_adev(spec: GyroSpec, tau_s, **kwargs):
    """Square root of :func:`analytic_avar`, deg/s."""
    return np.sqrt(analytic_avar(spec, tau_s, **kwargs))
