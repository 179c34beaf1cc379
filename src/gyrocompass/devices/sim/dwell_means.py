"""A simulated rig that gives dwell means directly: statistically exact, a thousand times faster.

The rig's stage, clock and motion are those of :class:`~gyrocompass.devices.sim.sim_rig.SimRig`
(the same stage errors for the same seed); its gyro draws each dwell's mean and its temperature
average from the gyro model's joint distribution (:mod:`gyrocompass.core.physics.dwell_noise`) instead
of producing every sample: white noise and dithered quantisation, every flicker component and
the Gauss-Markov wander, the rate random walk, the rate ramp, the turn-on bias, the temperature
coefficient over the thermal environment, the rate spikes where the lab has them, the Earth rate
at the stage's true angle and tilt, scale factor and nonlinearity, g-sensitivity; and the accelerometer's mean over each dwell (the
specific force through the stage's tilt, the readings' noise averaged).  What it leaves out: samples (a
session of it has none), the sensor's bandwidth (it shapes nothing a dwell mean sees once the
dwell is much longer than the filter's time constant), saturation and quantisation without
dithering noise.

An experiment sees the difference only in :func:`gyrocompass.experiments.measuring.dwell`, which asks
a rig that has :meth:`FastSimRig.dwell_summary` for the summary instead of averaging samples.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gyrocompass.core.physics.dwell_noise import ou_dwell, ou_gap, walk_dwell
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.core.physics.gyro_model import markov_terms
from gyrocompass.core.support.jsonable import decode_array, encode_array, generator_state, set_generator_state
from gyrocompass.devices.interfaces import GyroBlock
from gyrocompass.devices.sim.accelerometer import ACCEL_NOISE_G, ACCEL_RATE_HZ, SimAccelerometer
from gyrocompass.devices.sim.sim_rig import SimRigConfig
from gyrocompass.devices.sim.stage import SimStage
from gyrocompass.devices.sim.world import SimClock, SimWorld, Truth


def sample_span(t_start_s, t_end_s, t0_s: float, fs: float):
    """The samples a dwell from ``t_start_s`` to ``t_end_s`` holds, on the gyro's clock from
    ``t0_s`` at ``fs``: the first and last index, their count, the first and last sample's time
    and the span between them (at least one sample period); floats for floats, arrays for arrays
    (a batch of runs, :mod:`gyrocompass.campaigns.batched`)."""
    xp: Any = np if isinstance(t_start_s, np.ndarray) else math
    first = xp.floor((t_start_s - t0_s) * fs + 1e-9) + 1
    last = xp.floor((t_end_s - t0_s) * fs + 1e-9)
    t1, t2 = t0_s + first / fs, t0_s + last / fs
    T = np.maximum(t2 - t1, 1.0 / fs) if xp is np else max(t2 - t1, 1.0 / fs)
    return first, last, last - first + 1, t1, t2, T


def gauss_markov_means(x, over_gap, over_dwell, z_gap, z1, z2) -> np.ndarray:
    """Every run's Gauss-Markov states ``x`` (runs x K, updated in place) over the gap before a
    dwell (``over_gap``: :func:`~gyrocompass.core.physics.dwell_noise.ou_gap`'s factors) and over
    the dwell (``over_dwell``: :func:`~gyrocompass.core.physics.dwell_noise.ou_dwell`'s), with the
    standard normal draws ``z_gap``, ``z1``, ``z2`` (runs x K); returns the dwell mean of their sum
    per run.  The factors are runs x K, or 1 x K for every run alike."""
    from gyrocompass.devices.sim import _kernel  # numba: only a simulation needs it

    out = np.empty(x.shape[0])
    c = np.ascontiguousarray
    (a_gap, innov_gap), (a, m, l11, l21, l22) = over_gap, over_dwell
    _kernel.ou_dwell_steps(x, c(a_gap), c(innov_gap), c(z_gap), c(a), c(m), c(l11), c(l21), c(l22), c(z1), c(z2), out)
    return out


def walk_and_white(b, gap_s, n, T, z_gap, z1, z2, z_white, walk, spec):
    """The rate random walk over the gap before a dwell and over it (``walk`` its
    :func:`~gyrocompass.core.physics.dwell_noise.walk_dwell` factor), and the white part of the
    mean (angle random walk and dithered quantisation): the walk's share of the mean, the walk's
    state at the dwell's end, the white part (floats or arrays)."""
    w11, w21, w22 = walk
    xp: Any = np if isinstance(T, np.ndarray) else math
    b = b + xp.sqrt(spec.rrw_deg_s_rts**2 * gap_s) * z_gap
    share = b + w11 * z1
    b = b + (w21 * z1 + w22 * z2)
    white = xp.sqrt(spec.arw_deg_rts**2 / T + spec.quantization_deg_s**2 / (12.0 * n)) * z_white
    return share, b, white


def gyro_response_deg_s(x, spec):
    """What the gyro reads for the true input ``x`` (deg/s): its scale factor, asymmetric by sign,
    and its nonlinearity (floats or arrays)."""
    sf_pos = spec.scale_factor_error_ppm * 1e-6
    sf_neg = (spec.scale_factor_error_ppm + spec.scale_factor_asymmetry_ppm) * 1e-6
    nl = spec.nonlinearity_ppm_fs * 1e-6 / spec.range_deg_s
    if isinstance(x, np.ndarray):
        pos = x >= 0
        return x * (1.0 + np.where(pos, sf_pos, sf_neg)) + np.where(pos, nl, -nl) * x * x
    return x * (1.0 + (sf_pos if x >= 0 else sf_neg)) + (nl if x >= 0 else -nl) * x * x


def dwell_bias_deg_s(turn_on_deg_s, t1_s, t2_s, t0_s: float, spec, environment):
    """The deterministic bias of a dwell's mean: the turn-on bias, the rate ramp at the dwell's
    middle, the temperature coefficient over the environment's mean temperature (floats or
    arrays)."""
    return (turn_on_deg_s + spec.rate_ramp_deg_s2 * (0.5 * (t1_s + t2_s) - t0_s)
            + spec.temp_coeff_deg_s_per_c * (environment.mean_temperature_c(t1_s, t2_s) - spec.temp_ref_c))


def temperature_readings(t1_s, t2_s, t0_s: float, spec):
    """The thermometer's readings within a dwell, at their own rate from power-on: the first and
    last reading's times and their count (floats or arrays)."""
    ft = spec.temperature_rate_hz
    xp: Any = np if isinstance(t1_s, np.ndarray) else math
    j1 = xp.floor((t1_s - t0_s) * ft - 1e-9) + 1
    j2 = xp.floor((t2_s - t0_s) * ft + 1e-9)
    m = j2 - j1 + 1
    return t0_s + j1 / ft, t0_s + j2 / ft, (np.maximum(m, 0) if xp is np else max(0, m))


def temperature_mean_c(r1_s, r2_s, m, z, spec, environment):
    """The mean of ``m`` >= 1 readings from ``r1_s`` to ``r2_s``: the environment's mean between the
    first and the last (a smooth curve: the difference is of the order of the readings' spacing
    squared) plus the readings' noise, ``z`` a standard normal draw (floats or arrays)."""
    sig2 = spec.temperature_noise_c**2 + spec.temperature_resolution_c**2 / 12.0
    xp: Any = np if isinstance(m, np.ndarray) else math
    # (one reading: r1 == r2, a span of no time, whose mean is the temperature then)
    return environment.mean_temperature_c(r1_s, r2_s) + xp.sqrt(sig2 / m) * z


class DwellMeanGyro:
    """The gyro of :class:`FastSimRig`: no samples, dwell summaries (see the module notes)."""

    def __init__(self, config: SimRigConfig, world: SimWorld, seed: np.random.SeedSequence) -> None:
        spec = config.sensor
        self.spec = spec
        self.world = world
        self.sample_rate_hz = spec.sample_rate_hz
        self._rng = np.random.default_rng(seed)
        tau, sd = markov_terms(spec)
        self._tau, self._var = tau, sd * sd
        self._t0 = world.clock.now_s()
        self.turn_on_bias_deg_s = spec.bias_deg_s + spec.turn_on_bias_sd_deg_s * float(self._rng.standard_normal())
        self._x = self._rng.standard_normal(tau.size) * sd  # stationary start, as the full-rate gyro
        self._b = 0.0  # rate random walk
        self._t_state = self._t0
        self._k2 = spec.rrw_deg_s_rts**2
        self._dwell_moments: dict[float, tuple] = {}  # per dwell length: the coefficients repeat
        self._gap_moments: dict[float, tuple] = {}  # per gap between dwells

    def read(self) -> GyroBlock:
        """No samples: this gyro only summarises dwells."""
        return GyroBlock.empty()

    def describe(self) -> dict[str, Any]:
        """Kind and spec."""
        return {"kind": "DwellMeanGyro", "spec": self.spec.as_dict(), "turn_on_bias_deg_s": self.turn_on_bias_deg_s}

    def close(self) -> None:
        """Nothing to release."""


    def summary(self, t_start_s: float, t_end_s: float, stage_angle_deg: float, true_angle_deg: float) -> Dwell:
        """The summary of a dwell from ``t_start_s`` to ``t_end_s`` with the stage at rest."""
        spec = self.spec
        fs = spec.sample_rate_hz
        first, last, n, t1, t2, T = sample_span(t_start_s, t_end_s, self._t0, fs)
        if n < 1:
            raise ValueError(f"a dwell of {t_end_s - t_start_s:g} s holds no sample at {fs:g} Hz")
        k = self._x.size
        z = self._rng.standard_normal(3 * k + 4)
        key = round(T, 9)
        moments = self._dwell_moments.get(key)
        if moments is None:
            moments = self._dwell_moments[key] = (ou_dwell(self._tau, self._var, T), walk_dwell(self._k2, T))
        (a, c, l11, l21, l22), walk = moments
        # from the end of the last dwell to this one's start (moves, settling), then over the dwell
        gap = max(t1 - self._t_state, 0.0)
        gap_key = round(gap, 9)
        over_gap = self._gap_moments.get(gap_key)
        if over_gap is None:  # a run's gaps repeat too (the same moves and settling)
            over_gap = self._gap_moments[gap_key] = ou_gap(self._tau, self._var, gap_key)
            if len(self._gap_moments) > 256:
                self._gap_moments.clear()
        a_gap, innov_gap = over_gap
        x = self._x[None]
        out = gauss_markov_means(x, (a_gap[None], innov_gap[None]), (a[None], c[None], l11[None], l21[None], l22[None]),
                                 z[None, :k], z[None, k : 2 * k], z[None, 2 * k : 3 * k])
        self._x = x[0]
        share, self._b, white = walk_and_white(self._b, gap, n, T, z[3 * k], z[3 * k + 1], z[3 * k + 2], z[3 * k + 3],
                                               walk, spec)
        noise = float(out[0]) + share + white
        self._t_state = t2
        env = self.world.environment
        if self.world.is_static(t1, t2):
            x_in = float(np.asarray(self.world.input_rate_deg_s(true_angle_deg, 0.0, spec.cross_axis_sensitivity,
                                                                spec.g_sensitivity_deg_s_per_g)))
            if self.world.spikes.on:  # the spikes' share of the samples' mean (each sample holds 1/fs)
                x_in += self.world.spike_mean_deg_s(t1, t2 + 1.0 / fs)
            xs = gyro_response_deg_s(x_in, spec)
        else:
            # the stage turns during the dwell (carouseling): the mean of the samples' input over
            # the true motion, each sample standing for 1/fs about its time
            xs = self._turning_mean_deg_s(t1 - 0.5 / fs, t2 + 0.5 / fs)
            if self.world.spikes.on:
                xs += self.world.spike_mean_deg_s(t1, t2 + 1.0 / fs)
        bias = dwell_bias_deg_s(self.turn_on_bias_deg_s, t1, t2, self._t0, spec, env)
        r1, r2, m = temperature_readings(t1, t2, self._t0, spec)
        temp = temperature_mean_c(r1, r2, m, float(self._rng.standard_normal()), spec, env) if m else math.nan
        return Dwell(t1, t2, float(stage_angle_deg), xs + bias + noise, temp, int(n), int(m))

    def _turning_mean_deg_s(self, t0_s: float, t1_s: float) -> float:
        """The mean over ``[t0_s, t1_s]`` of the gyro's response to the true input while the stage
        moves (the scale factor and its nonlinearity on every instant's input), by Simpson's rule
        on a grid fine beside every term's period."""
        spec = self.spec
        n = 2 * max(64, int(math.ceil((t1_s - t0_s) * 4.0))) + 1  # four points a second, at least 129
        t = np.linspace(t0_s, t1_s, n)
        angle, rate = self.world.actual_angle_and_rate(t)
        x = np.asarray(self.world.input_rate_deg_s(angle, rate, spec.cross_axis_sensitivity,
                                                   spec.g_sensitivity_deg_s_per_g), dtype=float)
        return float(simpson_weights(n) @ gyro_response_deg_s(x, spec))

    def state_dict(self) -> dict[str, Any]:
        """The generator and the noise states."""
        return {"rng": generator_state(self._rng), "x": encode_array(self._x), "b": self._b, "t_state_s": self._t_state,
                "t0_s": self._t0, "turn_on_bias_deg_s": self.turn_on_bias_deg_s}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`; ValueError when malformed."""
        try:
            set_generator_state(self._rng, state["rng"])
            x = decode_array(state["x"])
            b, t_state, t0, bias = (float(state[k]) for k in ("b", "t_state_s", "t0_s", "turn_on_bias_deg_s"))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"dwell-mean gyro: malformed state ({exc})") from None
        if x.shape != self._x.shape:
            raise ValueError("dwell-mean gyro: the state belongs to another sensor model")
        self._x, self._b, self._t_state, self._t0, self.turn_on_bias_deg_s = x.copy(), b, t_state, t0, bias


class FastSimRig:
    """A simulated rig whose gyro summarises dwells (see the module notes)."""

    def __init__(self, config: SimRigConfig) -> None:
        self.config = config
        # the first two children are the full-rate rig's (the same stage errors for a seed)
        g_seed, s_seed, a_seed = np.random.SeedSequence(config.seed).spawn(3)
        self.world = SimWorld(config.truth, config.environment, SimClock(), spikes=config.spikes, seed=config.seed)
        self.clock = self.world.clock
        self.gyro = DwellMeanGyro(config, self.world, g_seed)
        self.stage = SimStage(config.stage, self.world, s_seed)
        self.accelerometer = SimAccelerometer(self.world, config.seed)
        self._accel_rng = np.random.default_rng(a_seed)

    @property
    def truth(self) -> Truth:
        """What the simulation knows and an experiment must estimate."""
        return self.world.truth

    def dwell_summary(self, dwell_s: float) -> Dwell:
        """Hold still for ``dwell_s`` (the clock advances) and return the dwell's summary."""
        t0 = self.clock.now_s()
        self.clock.sleep(dwell_s)
        angle = self.stage.angle_deg()
        true_angle = self.world.actual_angle_deg(t0)
        d = self.gyro.summary(t0, t0 + dwell_s, angle, true_angle)
        # the accelerometer's mean over the dwell: the specific force through the tilt, its readings' noise
        n = max(1, int(dwell_s * ACCEL_RATE_HZ))
        noise = (ACCEL_NOISE_G / math.sqrt(n)) * self._accel_rng.standard_normal(3)
        if self.world.is_static(t0, t0 + dwell_s):
            g = self.accelerometer.specific_force_g(true_angle)
        else:  # the mean specific force over the turn (Simpson's rule: a sinusoid of the angle)
            angles, _ = self.world.actual_angle_and_rate(np.linspace(t0, t0 + dwell_s, 17))
            g = tuple(simpson_weights(17) @ np.stack(self.world.specific_force_g(np.asarray(angles)), axis=1))
        return d.with_accel((g[0] + float(noise[0]), g[1] + float(noise[1]), g[2] + float(noise[2])))

    def describe(self) -> dict[str, Any]:
        """Kind, devices, truth and environment."""
        return {"kind": "sim-dwell-means", "gyro": self.gyro.describe(), "stage": self.stage.describe(),
                "truth": self.truth.as_dict(), "environment": self.world.environment.as_dict()}

    def state_dict(self) -> dict[str, Any]:
        """World, gyro and stage states."""
        return {"kind": "sim-dwell-means", "world": self.world.state_dict(), "gyro": self.gyro.state_dict(),
                "stage": self.stage.state_dict(), "accel_rng": generator_state(self._accel_rng)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue exactly from :meth:`state_dict`."""
        if not isinstance(state, dict) or state.get("kind") != "sim-dwell-means":
            raise ValueError("the saved rig state is not a dwell-mean simulated rig's")
        self.world.load_state_dict(state["world"])
        self.gyro.load_state_dict(state["gyro"])
        self.stage.load_state_dict(state["stage"])
        if "accel_rng" in state:
            try:
                set_generator_state(self._accel_rng, state["accel_rng"])
            except (KeyError, TypeError, ValueError) as exc:
                raise ValueError(f"dwell-mean rig: malformed accelerometer state ({exc})") from None

    def prepare(self, *, timeout_s: float = 600.0) -> None:
        """Nothing to do: the simulated stage starts at its zero."""

    def reacquire(self, last_angle_deg: float, *, timeout_s: float = 600.0) -> None:
        """Nothing to do: the restored state is exact."""

    def close(self) -> None:
        """Nothing to release."""


def simpson_weights(n: int) -> np.ndarray:
    """Simpson's rule on ``n`` (odd) equally spaced points, as weights of the mean over the span."""
    w = np.ones(n)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return w / w.sum()


def warm_kernels() -> None:
    """Load the compiled kernel this simulator calls (from numba's cache where it is there), so
    that a worker's first run does not pay for it."""
    from gyrocompass.devices.sim import _kernel

    one = np.zeros((1, 1))
    _kernel.ou_dwell_steps(one.copy(), one, one, one, one, one, one, one, one, one, one, np.zeros(1))
