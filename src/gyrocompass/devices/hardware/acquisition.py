"""Acquisition apart from the experiment: a thread samples, the experiment reads what came.

:class:`SampleBuffer` is the hand-off: the sampling side appends under a short lock and never
waits for the reader; :meth:`SampleBuffer.take` swaps the lists out.  :class:`AcquisitionStats`
keeps what a session reports about the stream: samples, achieved rate, the jitter and largest
interval between samples, the gaps (intervals over 1.5 periods) and the flagged samples by cause.

:class:`PolledGyro` is the host-polled path (spidev, FTDI): its thread reads one sample a
period on the host's monotonic clock, the temperature at its own rate, and counts an overrun
(the loop fell behind a whole period) as a gap instead of bunching the late samples.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from gyrocompass.core.conventions import AccelAxes
from gyrocompass.core.samples import FLAG_NAMES
from gyrocompass.devices.interfaces import DeviceError, GyroBlock, saturation_flags


class HardwareClock:
    """The host's monotonic clock, from the moment the rig was built."""

    def __init__(self) -> None:
        self._origin = time.monotonic()

    def now_s(self) -> float:
        """Seconds since the rig was built."""
        return time.monotonic() - self._origin

    def to_rig(self, monotonic_s: float) -> float:
        """A ``time.monotonic()`` reading on this clock."""
        return monotonic_s - self._origin

    def sleep(self, duration_s: float) -> None:
        """Wait (the acquisition threads keep sampling)."""
        if not (math.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"cannot sleep {duration_s} s")
        time.sleep(duration_s)


class ClockMapper:
    """A device's own time stamps placed on the host's clock.

    The offset is the smallest (host arrival - device time) seen over the last ``window_s``: the
    delay of the fastest delivery, which follows the drift between the two crystals (tens of ppm)
    while ignoring the jitter of USB delivery.  Mapped times never go back.
    """

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self._offsets: deque[tuple[float, float]] = deque()
        self._last = -math.inf

    def observe(self, arrival_s: float, device_s: float) -> None:
        """A sample stamped ``device_s`` by the device had arrived by ``arrival_s`` (host clock)."""
        self._offsets.append((arrival_s, arrival_s - device_s))
        while self._offsets and self._offsets[0][0] < arrival_s - self.window_s:
            self._offsets.popleft()

    def host_s(self, device_s: float) -> float:
        """A device time on the host clock (after at least one :meth:`observe`)."""
        t = device_s + min(o for _, o in self._offsets)
        t = max(t, self._last + 1e-6)
        self._last = t
        return t


class AcquisitionStats:
    """Running figures of a sample stream (see the module notes)."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.n = 0
        self.first_s: float | None = None
        self.last_s: float | None = None
        self.gaps = 0
        self.missing = 0
        self.max_interval_s = 0.0
        self._mean = 0.0
        self._m2 = 0.0
        self.flagged: dict[int, int] = {}
        self.counters: dict[str, int] = {}

    def add(self, t_s: float, flags: int) -> None:
        """One sample at ``t_s`` with its flags."""
        if self.last_s is not None:
            dt = t_s - self.last_s
            k = self.n  # intervals so far + 1
            delta = dt - self._mean
            self._mean += delta / k
            self._m2 += delta * (dt - self._mean)
            self.max_interval_s = max(self.max_interval_s, dt)
            if dt > 1.5 * self.period_s:
                self.gaps += 1
                self.missing += max(0, round(dt / self.period_s) - 1)
        else:
            self.first_s = t_s
        self.last_s = t_s
        self.n += 1
        if flags:
            for bit in FLAG_NAMES:
                if flags & bit:
                    self.flagged[bit] = self.flagged.get(bit, 0) + 1

    def count(self, what: str, n: int = 1) -> None:
        """Count an event of the transport (a corrupted frame, a duplicate)."""
        self.counters[what] = self.counters.get(what, 0) + n

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON values for the session (rate in Hz, times in s)."""
        span = (self.last_s - self.first_s) if (self.n > 1 and self.last_s is not None and self.first_s is not None) else 0.0
        return {"samples": self.n, "nominal_rate_hz": 1.0 / self.period_s,
                "achieved_rate_hz": (self.n - 1) / span if span > 0 else None,
                "interval_jitter_s": math.sqrt(self._m2 / (self.n - 2)) if self.n > 2 else None,
                "max_interval_s": self.max_interval_s, "gaps": self.gaps, "missing_samples": self.missing,
                "flagged": {FLAG_NAMES[b]: c for b, c in sorted(self.flagged.items())}, **self.counters}


class SampleBuffer:
    """Rate samples and temperature readings handed from a sampling thread to the experiment."""

    def __init__(self, range_deg_s: float | None = None) -> None:
        self._lock = threading.Lock()
        self._t: list[float] = []
        self._r: list[float] = []
        self._f: list[int] = []
        self._tt: list[float] = []
        self._tc: list[float] = []
        self.range_deg_s = range_deg_s
        self.error: str | None = None

    def add_rate(self, t_s: float, rate_deg_s: float, flags: int) -> None:
        """Append one rate sample (rig time)."""
        with self._lock:
            self._t.append(t_s)
            self._r.append(rate_deg_s)
            self._f.append(flags)

    def add_temperature(self, t_s: float, temperature_c: float) -> None:
        """Append one temperature reading (rig time)."""
        with self._lock:
            self._tt.append(t_s)
            self._tc.append(temperature_c)

    def fail(self, message: str) -> None:
        """The sampling side broke: :meth:`take` raises with this line (after handing over what came)."""
        self.error = message

    def take(self) -> GyroBlock:
        """Everything since the last call; DeviceError once the stream broke and nothing is left."""
        with self._lock:
            t, r, f, tt, tc = self._t, self._r, self._f, self._tt, self._tc
            self._t, self._r, self._f, self._tt, self._tc = [], [], [], [], []
        if not t and not tt and self.error is not None:
            raise DeviceError(self.error)
        rate = np.asarray(r, dtype=float)
        flags = np.asarray(f, dtype=np.int16)
        if self.range_deg_s is not None and rate.size:
            flags = flags | saturation_flags(rate, self.range_deg_s)
        return GyroBlock(np.asarray(t, dtype=float), rate, np.asarray(tt, dtype=float), np.asarray(tc, dtype=float), flags)


class ThreadedGyro:
    """What every gyro whose samples a thread acquires shares: the hand-off buffer, the stream's
    figures, the accelerometer readings, the thread's start and stop.  A subclass gives
    ``_loop`` (the thread's body, until ``_stop`` is set) and ``_release`` (the device, after the
    thread has stopped); ``has_accelerometer`` says whether ``take_accel`` gets readings."""

    has_accelerometer = False

    def _start_acquisition(self, rate_hz: float, range_deg_s: float | None, name: str) -> None:
        self._rate_hz = float(rate_hz)
        self.buffer = SampleBuffer(range_deg_s)
        self.stats = AcquisitionStats(1.0 / rate_hz)
        self._accel: list[tuple[float, float, float, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        raise NotImplementedError

    def _release(self) -> None:
        """Release the device (the thread has stopped)."""

    @property
    def sample_rate_hz(self) -> float:
        """The nominal rate, Hz."""
        return self._rate_hz

    def read(self) -> GyroBlock:
        """Everything acquired since the last call."""
        return self.buffer.take()

    def take_accel(self) -> list[tuple[float, float, float, float]]:
        """The accelerometer readings since the last call: (t_s, x_g, y_g, z_g)."""
        out, self._accel = self._accel, []
        return out

    def acquisition(self) -> dict[str, Any]:
        """The stream's figures (:class:`AcquisitionStats`)."""
        return self.stats.as_dict()

    def close(self) -> None:
        """Stop the thread and release the device; idempotent."""
        if not self._stop.is_set():
            self._stop.set()
            self._thread.join(timeout=2.0)
            self._release()


class StreamAccelerometer:
    """The :class:`~gyrocompass.devices.interfaces.Accelerometer` of a gyro that streams the
    part's accelerometer readings beside its rate (``take_accel()``: (t, x, y, z) of the part's
    axes since the last call), turned into the rig's axes by the rig file's mapping."""

    def __init__(self, source: Any, clock: HardwareClock, axes: AccelAxes | None = None) -> None:
        self.source, self.clock = source, clock
        self.axes = axes or AccelAxes()

    def readings_g(self, duration_s: float) -> np.ndarray:
        """The readings over the next ``duration_s``, ``(t_s, x, y, z)`` per row along the rig's axes."""
        self.source.take_accel()
        self.clock.sleep(duration_s)
        got = self.source.take_accel()
        if not got:
            raise DeviceError(f"no accelerometer reading in {duration_s:g} s (is the accelerometer wired?)")
        return self.axes.rows_to_rig(got)

    def mean_g(self, duration_s: float) -> tuple[float, float, float]:
        """The mean of :meth:`readings_g` over ``duration_s``."""
        x, y, z = self.readings_g(duration_s)[:, 1:].mean(axis=0)
        return float(x), float(y), float(z)


class PolledGyro(ThreadedGyro):
    """A :class:`~gyrocompass.devices.interfaces.Gyro` whose thread polls a sensor (see the module notes).

    Parameters
    ----------
    read_rate : callable
        One sample: () -> (deg/s, flags).
    read_temperature : callable
        One reading: () -> degC or None (a failed reading).
    clock : HardwareClock
        The rig's clock (time stamps).
    rate_hz, temperature_rate_hz : float
        The sampling rates.
    range_deg_s : float
        The sensor's range (samples at it are flagged saturated).
    describe : callable
        The sensor's description.
    close : callable
        Releases the sensor.
    """

    def __init__(self, read_rate: Callable[[], tuple[float, int]], read_temperature: Callable[[], float | None],
                 clock: HardwareClock, *, rate_hz: float, temperature_rate_hz: float = 2.0, range_deg_s: float,
                 describe: Callable[[], dict[str, Any]], close: Callable[[], None],
                 read_accel: Callable[[], tuple[float, float, float] | None] | None = None, accel_rate_hz: float = 10.0) -> None:
        if not (0 < rate_hz <= 20_000) or not (0 < temperature_rate_hz <= rate_hz):
            raise ValueError(f"rate_hz={rate_hz} and temperature_rate_hz={temperature_rate_hz} must be > 0, "
                             "the temperature's no faster than the rate's")
        self._read_rate, self._read_temp, self._describe, self._close = read_rate, read_temperature, describe, close
        self.clock = clock
        self._temp_period = 1.0 / temperature_rate_hz
        self._read_accel, self._accel_period = read_accel, 1.0 / accel_rate_hz
        self.has_accelerometer = read_accel is not None
        self._start_acquisition(rate_hz, range_deg_s, "gyro acquisition")

    def _loop(self) -> None:
        period = 1.0 / self._rate_hz
        next_t = time.monotonic()
        next_temp = next_accel = next_t
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if now < next_t:
                    time.sleep(next_t - now)
                rate, flags = self._read_rate()
                t = self.clock.to_rig(time.monotonic())
                self.buffer.add_rate(t, rate, flags)
                self.stats.add(t, flags)
                now = time.monotonic()
                if now >= next_temp:
                    temp = self._read_temp()
                    if temp is None:
                        self.stats.count("temperature_parity_errors")
                    else:
                        self.buffer.add_temperature(self.clock.to_rig(now), temp)
                    next_temp += self._temp_period
                    if next_temp < now:
                        next_temp = now + self._temp_period
                if self._read_accel is not None and now >= next_accel:
                    g = self._read_accel()
                    if g is not None:
                        self._accel.append((self.clock.to_rig(now), *g))
                    next_accel = max(next_accel + self._accel_period, now)
                next_t += period
                if now - next_t > period:  # fell behind by a whole period: skip, the gap shows
                    next_t += math.floor((now - next_t) / period) * period
        except DeviceError as exc:
            self.buffer.fail(str(exc))
        except Exception as exc:  # a transport's own exception: one line, never a dead thread unnoticed
            self.buffer.fail(f"gyro acquisition stopped: {type(exc).__name__}: {exc}")

    def describe(self) -> dict[str, Any]:
        """The sensor, the rates, and the stream's figures so far."""
        return {**self._describe(), "rate_hz": self._rate_hz, "temperature_rate_hz": 1.0 / self._temp_period,
                "path": "host-polled"}

    def _release(self) -> None:
        self._close()
