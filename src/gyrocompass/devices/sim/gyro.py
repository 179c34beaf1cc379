"""A simulated gyro with its temperature sensor, producing samples in constant memory.

Noise streams are drawn from separate generators spawned from one seed (white noise, slow bias,
turn-on bias, temperature noise), each consumed strictly in sample order, so a
run gives bit-identical samples whatever the read sizes.
"""

from __future__ import annotations

import math

import numpy as np

from gyrocompass.core.physics.gyro_model import GyroSpec, markov_terms
from gyrocompass.core.support.jsonable import decode_array, encode_array, generator_state, set_generator_state
from gyrocompass.devices.interfaces import GyroBlock, saturation_flags
from gyrocompass.devices.sim.world import SimWorld

_CHUNK = 1 << 17
_SLOW_BATCH = 4096


class SimGyro:
    """The :class:`~gyrocompass.devices.interfaces.Gyro` of a simulated rig.

    Parameters
    ----------
    spec : GyroSpec
        The error model.
    world : SimWorld
        Shared clock, truth and stage motion.
    seed : int or numpy.random.SeedSequence
        Seed of all its noise.
    """

    def __init__(self, spec: GyroSpec, world: SimWorld, seed) -> None:
        self.spec = spec
        self.world = world
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        streams = ss.spawn(4)
        self._rng_white = np.random.default_rng(streams[0])
        self._rng_slow = np.random.default_rng(streams[1])
        rng_turn_on = np.random.default_rng(streams[2])
        self._rng_temp = np.random.default_rng(streams[3])
        fs = spec.sample_rate_hz
        self.sample_rate_hz = fs
        self._t0 = world.clock.now_s()  # power-on time: sample k is at t0 + k / fs
        self._k = 0
        self._kt = 0  # next temperature sample
        self._lp: np.ndarray | None = None  # low-pass state, set at the first sample
        self._osr = spec.oversampling
        self._alpha = math.exp(-2.0 * math.pi * spec.bandwidth_hz / (fs * self._osr))
        self._sigma_w = spec.arw_deg_rts * math.sqrt(fs * self._osr)
        self._sf_pos = spec.scale_factor_error_ppm * 1e-6
        self._sf_neg = (spec.scale_factor_error_ppm + spec.scale_factor_asymmetry_ppm) * 1e-6
        self._nl = spec.nonlinearity_ppm_fs * 1e-6 / spec.range_deg_s
        self.turn_on_bias_deg_s = spec.bias_deg_s + spec.turn_on_bias_sd_deg_s * float(rng_turn_on.standard_normal())
        # slow bias at a low rate: flicker components and random walk
        T, sd = markov_terms(spec)
        need_hz = max(1.0, 20.0 / T.min()) if T.size else 1.0
        decim = 1
        while fs / (decim * 2) >= need_hz and decim < 1 << 20:
            decim *= 2
        self._decim = decim
        fs_low = fs / decim
        self._a = np.exp(-1.0 / (fs_low * T)) if T.size else np.empty(0)
        self._innov = sd * np.sqrt(1.0 - self._a**2) if T.size else np.empty(0)
        self._states = self._rng_slow.standard_normal(T.size) * sd if T.size else np.empty(0)
        self._rrw_step = spec.rrw_deg_s_rts / math.sqrt(fs_low)
        self._rrw = 0.0
        self._slow = np.empty(0)  # slow bias (flicker + walk) at low-rate indices from _j_base
        self._j_base = 0
        self._j_next = 0  # next low-rate index to generate
        self._white = np.empty(_CHUNK * self._osr)

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        """Every random generator and every filter and noise state, as plain JSON values.

        The derived constants come from the spec and are not saved; the scratch buffer is not
        state.
        """
        return {
            "rng_white": generator_state(self._rng_white), "rng_slow": generator_state(self._rng_slow),
            "rng_temp": generator_state(self._rng_temp), "t0_s": self._t0, "k": self._k, "kt": self._kt,
            "lp": None if self._lp is None else encode_array(self._lp), "states": encode_array(self._states),
            "rrw": self._rrw, "slow": encode_array(self._slow), "j_base": self._j_base, "j_next": self._j_next,
            "turn_on_bias_deg_s": self.turn_on_bias_deg_s,
        }

    def load_state_dict(self, state: dict) -> None:
        """Continue from :meth:`state_dict`; ValueError when malformed."""
        try:
            for name in ("rng_white", "rng_slow", "rng_temp"):
                set_generator_state(getattr(self, f"_{name}"), state[name])
            ints = {k: state[k] for k in ("k", "kt", "j_base", "j_next")}
            if any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in ints.values()):
                raise ValueError(f"sample counters must be whole numbers >= 0: {ints}")
            states = decode_array(state["states"])
            slow = decode_array(state["slow"])
            lp = None if state["lp"] is None else decode_array(state["lp"])
            t0, rrw, bias = float(state["t0_s"]), float(state["rrw"]), float(state["turn_on_bias_deg_s"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"simulated gyro: malformed state ({exc})") from None
        if states.shape != self._states.shape or (lp is not None and lp.shape != (2,)) or slow.ndim != 1:
            raise ValueError("simulated gyro: the state belongs to another sensor model")
        self._t0, self._k, self._kt = t0, ints["k"], ints["kt"]
        self._lp, self._states, self._rrw, self._slow = lp, states.copy(), rrw, slow.copy()
        self._j_base, self._j_next, self.turn_on_bias_deg_s = ints["j_base"], ints["j_next"], bias

    def close(self) -> None:
        """Nothing to release."""

    # ------------------------------------------------------------------ slow part
    def _ensure_slow(self, j_last: int) -> None:
        """Have the slow bias for low-rate indices up to ``j_last`` (and drop what is past)."""
        if j_last < self._j_next:
            return
        count = max(j_last + 1 - self._j_next, _SLOW_BATCH)
        draws = self._rng_slow.standard_normal((count, self._a.size + 1))
        vals = np.empty(count)
        from gyrocompass.devices.sim import _kernel  # numba: only a simulation needs it

        self._rrw = _kernel.slow_bias(draws, self._a, self._innov, self._states, self._rrw_step, self._rrw, vals)
        j = np.arange(self._j_next, self._j_next + count)
        t = self._t0 + j * self._decim / self.sample_rate_hz
        vals += self._deterministic_bias(t)
        keep_from = max(self._j_base, (self._k // self._decim) - 1)
        old = self._slow[keep_from - self._j_base :]
        self._slow = np.concatenate((old, vals))
        self._j_base = keep_from
        self._j_next += count

    def _deterministic_bias(self, t: np.ndarray) -> np.ndarray:
        spec = self.spec
        temp = self.world.environment.temperature_c(t)
        return (
            self.turn_on_bias_deg_s
            + spec.rate_ramp_deg_s2 * (t - self._t0)
            + spec.temp_coeff_deg_s_per_c * (temp - spec.temp_ref_c)
        )

    # ------------------------------------------------------------------ reading
    def _samples(self, n: int, out: np.ndarray) -> None:
        """Next ``n`` output samples into ``out`` (n <= chunk)."""
        fs = self.sample_rate_hz
        k0 = self._k
        t_first = self._t0 + k0 / fs
        if self.world.is_static(t_first, self._t0 + (k0 + n - 1) / fs):
            ang = self.world.actual_angle_deg(t_first)
            rate_in = np.atleast_1d(
                np.asarray(self.world.input_rate_deg_s(ang, 0.0, self.spec.cross_axis_sensitivity, self.spec.g_sensitivity_deg_s_per_g), dtype=float)
            )
        else:
            t = self._t0 + (k0 + np.arange(n)) / fs
            ang, rate = self.world.actual_angle_and_rate(t)
            rate_in = np.asarray(
                self.world.input_rate_deg_s(ang, rate, self.spec.cross_axis_sensitivity, self.spec.g_sensitivity_deg_s_per_g),
                dtype=float,
            )
        spikes = self.world.spike_rate_deg_s(self._t0 + (k0 + np.arange(n)) / fs) if self.world.spikes.on else None
        if spikes is not None:  # a knock adds to the rate the sensing element feels
            rate_in = np.broadcast_to(rate_in, (n,)) + spikes
        self._ensure_slow((k0 + n - 1) // self._decim + 1)
        white = self._white[: n * self._osr]
        self._rng_white.standard_normal(n * self._osr, out=white)
        if self._lp is None:
            # start the low-pass in its steady state for the first input
            self._lp = np.full(2, float(rate_in[0]))
        from gyrocompass.devices.sim import _kernel

        _kernel.gyro_samples(
            white, self._sigma_w, self._osr, rate_in, self._slow, self._j_base, k0, self._decim, self._lp, self.spec.filter_order,
            self._alpha,
            self._sf_pos, self._sf_neg, self._nl, self.spec.quantization_deg_s, self.spec.range_deg_s, out,
        )
        self._k += n

    def _temperatures(self, until_s: float) -> tuple[np.ndarray, np.ndarray]:
        spec = self.spec
        dt = 1.0 / spec.temperature_rate_hz
        last = int(math.floor((until_s - self._t0) / dt + 1e-9))
        if last < self._kt:
            e = np.empty(0)
            return e, e
        j = np.arange(self._kt, last + 1)
        t = self._t0 + j * dt
        temp = self.world.environment.temperature_c(t) + spec.temperature_noise_c * self._rng_temp.standard_normal(j.size)
        if spec.temperature_resolution_c > 0:
            temp = np.round(temp / spec.temperature_resolution_c) * spec.temperature_resolution_c
        self._kt = last + 1
        return t, temp

    def pending_samples(self) -> int:
        """Samples acquired up to the clock's now and not yet read."""
        now = self.world.clock.now_s()
        return max(0, int(math.floor((now - self._t0) * self.sample_rate_hz + 1e-9)) + 1 - self._k)

    def read(self, max_samples: int | None = None) -> GyroBlock:
        """Samples acquired since the last read, up to the clock's now (at most ``max_samples``)."""
        n = self.pending_samples()
        if max_samples is not None:
            n = min(n, int(max_samples))
        if n <= 0:
            return GyroBlock.empty()
        rate = np.empty(n)
        done = 0
        while done < n:
            k = min(_CHUNK, n - done)
            self._samples(k, rate[done : done + k])
            done += k
        t = self._t0 + (self._k - n + np.arange(n)) / self.sample_rate_hz
        tt, temp = self._temperatures(float(t[-1]))
        return GyroBlock(t, rate, tt, temp, saturation_flags(rate, self.spec.range_deg_s))

    def describe(self) -> dict:
        """Kind, spec and the turn-on bias drawn at power-on."""
        return {"kind": "SimGyro", "spec": self.spec.as_dict(), "turn_on_bias_deg_s": self.turn_on_bias_deg_s}
