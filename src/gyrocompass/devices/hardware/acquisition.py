"""Acquisition apart from the experiment: a thread samples, the experiment reads what came.

:class:`SampleBuffer` is the hand-off: the sampling side appends under a short lock and never
waits for the reader; :meth:`SampleBuffer.take` swaps the lists out, after the reader has waited
(a bounded time, :meth:`SampleBuffer.wait_for_stamp`) for the samples stamped up to its now where
they reach the hand-off late.  :class:`AcquisitionStats`
keeps what a session reports about the stream: samples, achieved rate, the jitter and largest
interval between samples, the gaps (intervals over 1.5 periods) and the flagged samples by cause.

The host-polled path (spidev, FTDI) reads one sample a period on the host's monotonic clock, the
temperature and the accelerometer at their own rates, and counts an overrun (the loop fell behind
a whole period) as a gap instead of bunching the late samples (:class:`PollSchedule`).  A hardware
rig samples in a process of its own (:class:`ProcessPolledGyro`), which the experiment's
computing cannot delay: against a stub part at 1 kHz, a thread of the main process reached
999 Hz with the main thread idle but 333 Hz with it busy (measured here at the default 5-ms switch
interval; 999 Hz at 0.5 ms).  :class:`PolledGyro`, the in-process thread, lowers the switch
interval while it samples, which serves it against a busy main thread but not against one the OS
preempted while holding the GIL, as a loaded machine does.
"""

from __future__ import annotations

import bisect

import math
import os
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from gyrocompass.core.conventions import AccelAxes
from gyrocompass.core.records.samples import FLAG_NAMES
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

    The target offset is the smallest (host arrival - device time) seen over the last
    ``window_s``: the delay of the fastest delivery, which follows the drift between the two
    crystals (tens of ppm) while ignoring the jitter of USB delivery.  The offset in use moves
    toward it at most ``max_slew`` seconds per device second (0.5 %, fifty times a bad crystal's
    error), so the mapped stamps keep the device's even spacing: a step of the target (a fast
    delivery after slow ones on a loaded host, or the window losing its fastest) would otherwise
    squeeze samples a microsecond apart or leave a false gap, which bends an Allan curve.
    Mapped times never go back.
    """

    def __init__(self, window_s: float = 2.0, *, max_slew: float = 5e-3) -> None:
        self.window_s, self.max_slew = window_s, max_slew
        self._offsets: deque[tuple[float, float]] = deque()
        self._last = -math.inf
        self._offset: float | None = None
        self._last_device: float | None = None

    def observe(self, arrival_s: float, device_s: float) -> None:
        """A sample stamped ``device_s`` by the device had arrived by ``arrival_s`` (host clock)."""
        offset = arrival_s - device_s
        # the window's minimum kept at the front: an earlier offset that is not smaller than this
        # one leaves the window before it and can never be the minimum again (the minimum over the
        # window at every read, without going through a thousand offsets a sample at 1 kHz)
        while self._offsets and self._offsets[-1][1] >= offset:
            self._offsets.pop()
        self._offsets.append((arrival_s, offset))
        while self._offsets[0][0] < arrival_s - self.window_s:
            self._offsets.popleft()

    def host_s(self, device_s: float) -> float:
        """A device time on the host clock (after at least one :meth:`observe`)."""
        target = self._offsets[0][1]
        if self._offset is None or self._last_device is None:
            self._offset = target
        else:
            step = self.max_slew * max(device_s - self._last_device, 0.0)
            self._offset += min(max(target - self._offset, -step), step)
        self._last_device = device_s
        t = device_s + self._offset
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


#: The longest a read of a self-stamping device waits for the samples stamped before its now that
#: are still on their way (:meth:`ThreadedGyro.read`), s.
BACKLOG_WAIT_S = 1.0


class SampleBuffer:
    """Rate samples and temperature readings handed from a sampling thread to the experiment."""

    def __init__(self, range_deg_s: float | None = None) -> None:
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)  # a reader waiting for a stamp (see wait_for_stamp)
        self._waiting = 0
        self._newest = -math.inf  # the newest rate sample's stamp, taken or not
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
            self._newest = t_s
            if self._waiting:
                self._arrived.notify_all()

    def add_temperature(self, t_s: float, temperature_c: float) -> None:
        """Append one temperature reading (rig time)."""
        with self._lock:
            self._tt.append(t_s)
            self._tc.append(temperature_c)

    def fail(self, message: str) -> None:
        """The sampling side broke: :meth:`feed_dwell` raises with this line (after handing over what came)."""
        with self._lock:
            self.error = message
            self._arrived.notify_all()

    def wait_for_stamp(self, until_s: float, timeout_s: float) -> bool:
        """Wait, at most ``timeout_s``, until a rate sample stamped at ``until_s`` or later has
        come (so every one stamped before it is here: the stream is in time order) or the
        stream broke.  Whether it came."""
        with self._lock:
            self._waiting += 1
            try:
                return self._arrived.wait_for(lambda: self._newest >= until_s or self.error is not None,
                                              timeout=timeout_s) and self._newest >= until_s
            finally:
                self._waiting -= 1

    def take(self, until_s: float = math.inf) -> GyroBlock:
        """Everything since the last call stamped up to ``until_s`` (the rest is kept for the
        next); DeviceError once the stream broke and nothing is left."""
        with self._lock:
            n = bisect.bisect_right(self._t, until_s)
            m = bisect.bisect_right(self._tt, until_s)
            t, r, f, tt, tc = self._t[:n], self._r[:n], self._f[:n], self._tt[:m], self._tc[:m]
            self._t, self._r, self._f, self._tt, self._tc = self._t[n:], self._r[n:], self._f[n:], self._tt[m:], self._tc[m:]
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

    def _start_acquisition(self, rate_hz: float, range_deg_s: float | None, name: str, *,
                           read_clock: HardwareClock | None = None) -> None:
        """Start the thread.  ``read_clock``, where the samples reach the hand-off late (a device
        that stamps its own, mapped onto this clock by :class:`ClockMapper`; a sampling process
        that sends them in batches): a read hands over those stamped up to its now, and waits
        for the ones still on their way (:meth:`read`)."""
        self._rate_hz = float(rate_hz)
        self._read_clock = read_clock
        self.buffer = SampleBuffer(range_deg_s)
        self.stats = AcquisitionStats(1.0 / rate_hz)
        self._accel: list[tuple[float, float, float, float]] = []
        self._accel_lock = threading.Lock()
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
        """Everything acquired since the last call, up to the clock's now.  A device that stamps
        its own samples has them mapped onto the host's clock with a slewed offset
        (:class:`ClockMapper`), which keeps their spacing but can put the newest a few ms after
        the host's now while it works off a late start; those wait for the next read.  Where
        the samples reach the hand-off late (the transport's backlog: the USB and pty buffers,
        a sampling process' batches, a reading thread that a loaded machine schedules late),
        the read waits, at most :data:`BACKLOG_WAIT_S`, for those stamped up to its now, so
        that a dwell's block holds the dwell's last samples instead of handing them to whatever
        the experiment records next (the move)."""
        clock = self._read_clock
        if clock is None:
            return self.buffer.take(math.inf)
        now = clock.now_s()
        self.buffer.wait_for_stamp(now, BACKLOG_WAIT_S)
        return self.buffer.take(now)

    def add_accel(self, t_s: float, x_g: float, y_g: float, z_g: float) -> None:
        """Append one accelerometer reading (the acquisition side), under the hand-off's lock."""
        with self._accel_lock:
            self._accel.append((t_s, x_g, y_g, z_g))

    def take_accel(self) -> list[tuple[float, float, float, float]]:
        """The accelerometer readings since the last call: (t_s, x_g, y_g, z_g)."""
        with self._accel_lock:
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
        """The readings handed over during the next ``duration_s``, ``(t_s, x, y, z)`` per row along
        the rig's axes.

        A reading is stamped when it was asked for and handed over when it came, so one taken just
        before the wait can arrive in it (and is kept: consecutive waits of a dwell lose none)."""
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


class PollSchedule:
    """The host-polled sampling loop: one rate sample a period on the monotonic clock, the
    temperature and the accelerometer at their own rates; an overrun (the loop fell behind a whole
    period) is skipped so that the gap shows, instead of bunching the late samples.  What it reads
    goes to ``sink`` (``rate(t, deg_s, flags)``, ``temperature(t, c)``, ``accel(t, x, y, z)``,
    ``count(name)``; times are ``time.monotonic()`` readings) until ``stop`` is set."""

    def __init__(self, part: Any, *, rate_hz: float, temperature_rate_hz: float, accel_rate_hz: float,
                 with_accel: bool) -> None:
        self.part, self.period = part, 1.0 / rate_hz
        self.temp_period, self.accel_period = 1.0 / temperature_rate_hz, 1.0 / accel_rate_hz
        self.with_accel = with_accel

    def run(self, sink: Any, stop: Any) -> None:
        """Sample until ``stop.is_set()``; a part's exception goes up to the caller."""
        part, period = self.part, self.period
        next_t = time.monotonic()
        next_temp = next_accel = next_t
        while not stop.is_set():
            now = time.monotonic()
            if now < next_t:
                time.sleep(next_t - now)
            rate, flags = part.read_rate()
            sink.rate(time.monotonic(), rate, flags)
            now = time.monotonic()
            if now >= next_temp:
                temp = part.read_temperature()
                if temp is None:
                    sink.count("temperature_parity_errors")
                else:
                    sink.temperature(now, temp)
                next_temp += self.temp_period
                if next_temp < now:
                    next_temp = now + self.temp_period
            if self.with_accel and now >= next_accel:
                g = part.read_accel_g()
                if g is not None:
                    sink.accel(now, *g)
                next_accel = max(next_accel + self.accel_period, now)
            next_t += period
            if now - next_t > period:  # fell behind by a whole period: skip, the gap shows
                next_t += math.floor((now - next_t) / period) * period


class _Callables:
    """A part made of the three reading functions :class:`PolledGyro` is given."""

    def __init__(self, read_rate, read_temperature, read_accel) -> None:
        self.read_rate, self.read_temperature, self.read_accel_g = read_rate, read_temperature, read_accel


#: the interpreter's switch interval while host-polled threads sample, s: a thread that holds the
#: GIL (the experiment's own computing) gives it up this often, so the sampling thread is served
#: within a fraction of a period (at the default 5 ms a CPU-bound main thread held a 1-kHz poll to
#: a third of its rate)
POLL_SWITCH_INTERVAL_S = 2e-4
_switch_lock = threading.Lock()
_switch_users = [0, 0.005]  # threads polling now, the interval to restore


class _HostPolledGyro(ThreadedGyro):
    """What the two host-polled gyros share: the rates' check, the readings (stamped on the host's
    monotonic clock by :class:`PollSchedule`) put on the rig's clock and into the hand-off, and
    the description."""

    def _polled(self, clock: HardwareClock, rate_hz: float, temperature_rate_hz: float) -> None:
        if not (0 < rate_hz <= 20_000) or not (0 < temperature_rate_hz <= rate_hz):
            raise ValueError(f"rate_hz={rate_hz} and temperature_rate_hz={temperature_rate_hz} must be > 0, "
                             "the temperature's no faster than the rate's")
        self.clock = clock
        self._temp_period = 1.0 / temperature_rate_hz

    # the sink of the schedule
    def rate(self, t_mono: float, rate: float, flags: int) -> None:
        """One rate sample (monotonic time)."""
        t = self.clock.to_rig(t_mono)
        self.buffer.add_rate(t, rate, flags)
        self.stats.add(t_mono, flags)  # the stream's regularity, on a clock that does not jump

    def temperature(self, t_mono: float, temp_c: float) -> None:
        """One temperature reading (monotonic time)."""
        self.buffer.add_temperature(self.clock.to_rig(t_mono), temp_c)

    def accel(self, t_mono: float, x_g: float, y_g: float, z_g: float) -> None:
        """One accelerometer reading (monotonic time)."""
        self.add_accel(self.clock.to_rig(t_mono), x_g, y_g, z_g)

    def count(self, what: str, n: int = 1) -> None:
        """Count an event of the transport."""
        self.stats.count(what, n)

    def _part_description(self) -> dict[str, Any]:
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """The sensor, the rates and the sampling path."""
        return {**self._part_description(), "rate_hz": self._rate_hz, "temperature_rate_hz": 1.0 / self._temp_period,
                "path": "host-polled"}


class PolledGyro(_HostPolledGyro):
    """A :class:`~gyrocompass.devices.interfaces.Gyro` whose thread polls a sensor (see the module notes).

    While it samples, the interpreter's switch interval is :data:`POLL_SWITCH_INTERVAL_S` (restored
    when the last one closes).  That serves the thread against a busy main thread of the same
    process; it cannot against a main thread the OS preempted while holding the GIL, which a
    loaded machine does: :class:`ProcessPolledGyro` samples in a process of its own.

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
        self._polled(clock, rate_hz, temperature_rate_hz)
        self._describe, self._close = describe, close
        self.has_accelerometer = read_accel is not None
        self._schedule = PollSchedule(_Callables(read_rate, read_temperature, read_accel), rate_hz=rate_hz,
                                      temperature_rate_hz=temperature_rate_hz, accel_rate_hz=accel_rate_hz,
                                      with_accel=read_accel is not None)
        with _switch_lock:
            if _switch_users[0] == 0:
                _switch_users[1] = sys.getswitchinterval()
                sys.setswitchinterval(min(_switch_users[1], POLL_SWITCH_INTERVAL_S))
            _switch_users[0] += 1
        self._switch_held = True
        self._start_acquisition(rate_hz, range_deg_s, "gyro acquisition")

    def _loop(self) -> None:
        try:
            self._schedule.run(self, self._stop)
        except DeviceError as exc:
            self.buffer.fail(str(exc))
        except Exception as exc:  # a transport's own exception: one line, never a dead thread unnoticed
            self.buffer.fail(f"gyro acquisition stopped: {type(exc).__name__}: {exc}")

    def _part_description(self) -> dict[str, Any]:
        return self._describe()

    def _release(self) -> None:
        with _switch_lock:
            if self._switch_held:
                self._switch_held = False
                _switch_users[0] -= 1
                if _switch_users[0] == 0:
                    sys.setswitchinterval(_switch_users[1])
        self._close()


class _Batches:
    """The child process's sink: readings gathered and sent to the parent every ``flush_s``."""

    def __init__(self, conn: Any, flush_s: float = 0.02) -> None:
        self.conn, self.flush_s = conn, flush_s
        self._next = time.monotonic() + flush_s
        self._clear()

    def _clear(self) -> None:
        self.t: list[float] = []
        self.r: list[float] = []
        self.f: list[int] = []
        self.temps: list[tuple[float, float]] = []
        self.accels: list[tuple[float, float, float, float]] = []
        self.counts: dict[str, int] = {}

    def rate(self, t: float, rate: float, flags: int) -> None:
        self.t.append(t)
        self.r.append(rate)
        self.f.append(flags)
        if t >= self._next:
            self.flush()

    def temperature(self, t: float, c: float) -> None:
        self.temps.append((t, c))

    def accel(self, t: float, x: float, y: float, z: float) -> None:
        self.accels.append((t, x, y, z))

    def count(self, what: str) -> None:
        self.counts[what] = self.counts.get(what, 0) + 1

    def flush(self) -> None:
        self.conn.send(("data", self.t, self.r, self.f, self.temps, self.accels, self.counts))
        self._clear()
        self._next = time.monotonic() + self.flush_s


def raise_sampling_priority() -> str:
    """Ask the OS to serve this process first when it wakes: real-time round-robin at a low
    real-time priority where allowed (root, or CAP_SYS_NICE), else a nice of -10, else nothing.
    The sampler sleeps between samples, so it takes little CPU either way (and Linux keeps 5 % of
    every second for the rest while real-time tasks run).  Returns what was granted, in words."""
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(10))
        return "real-time (SCHED_RR 10)"
    except (AttributeError, OSError):
        pass
    try:
        os.nice(-10)
        return "nice -10"
    except (AttributeError, OSError):
        return "normal (no permission to raise it: grant CAP_SYS_NICE for a steadier rate on a busy machine)"


def _poll_in_child(opener: Callable[[], Any], rates: tuple[float, float, float], conn: Any, stop: Any) -> None:
    """The body of :class:`ProcessPolledGyro`'s process: open the part, say so, poll, report.

    A terminal's Ctrl-C and Ctrl-\\ reach every process of its foreground group, this one too:
    it ignores them and samples on until the run, which decides to stop, closes the gyro (it died
    of the KeyboardInterrupt, with a traceback of its own, and the samples still to come were lost).
    SIGTERM and SIGHUP keep their default: they end it at once, as its parent's clean-up does."""
    import signal

    for name in ("SIGINT", "SIGQUIT"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    priority = raise_sampling_priority()
    try:
        part = opener()
    except Exception as exc:  # noqa: BLE001 - every failure to open is the parent's one line
        conn.send(("error", str(exc) if isinstance(exc, DeviceError) else f"{type(exc).__name__}: {exc}"))
        return
    try:
        with_accel = bool(getattr(part, "has_accelerometer", False))
        conn.send(("ready", {**part.describe(), "sampling_priority": priority}, with_accel))
        sink = _Batches(conn)
        schedule = PollSchedule(part, rate_hz=rates[0], temperature_rate_hz=rates[1], accel_rate_hz=rates[2],
                                with_accel=with_accel)
        try:
            schedule.run(sink, stop)
            sink.flush()
            conn.send(("end",))
        except Exception as exc:  # noqa: BLE001
            sink.flush()
            conn.send(("error", str(exc) if isinstance(exc, DeviceError) else
                       f"gyro acquisition stopped: {type(exc).__name__}: {exc}"))
    except (BrokenPipeError, EOFError, OSError):
        pass  # the parent is gone
    finally:
        try:
            part.close()
        except Exception:  # noqa: BLE001
            pass


class ProcessPolledGyro(_HostPolledGyro):
    """A host-polled :class:`~gyrocompass.devices.interfaces.Gyro` sampled in a process of its own.

    The process opens the part itself (``opener``, a picklable callable that returns an object with
    ``read_rate``, ``read_temperature``, ``describe``, ``close`` and, where ``has_accelerometer``,
    ``read_accel_g``: :class:`~gyrocompass.devices.hardware.scc1300.SCC1300` started on its
    ports), polls it on :class:`PollSchedule` with a GIL of its own, so nothing the experiment
    computes delays a sample (it asks for real-time priority too, where allowed:
    :func:`raise_sampling_priority`), and sends the readings in batches every 20 ms; a thread here puts
    them into the hand-off and the stream's figures.  A part that cannot be opened, or fails
    later, is the one line it raised.  The process is spawned (not forked: a forked child would
    inherit locks and USB handles mid-use) and ends with the gyro's :meth:`close`, or with this
    process.

    Parameters
    ----------
    opener : callable
        Opens and starts the part, in the child.
    clock : HardwareClock
        The rig's clock: ``time.monotonic()`` is the same clock in both processes.
    rate_hz, temperature_rate_hz, accel_rate_hz : float
        The sampling rates.
    range_deg_s : float
        The sensor's range (samples at it are flagged saturated).
    start_timeout_s : float
        The longest wait for the part to be opened, s.
    """

    def __init__(self, opener: Callable[[], Any], clock: HardwareClock, *, rate_hz: float,
                 temperature_rate_hz: float = 2.0, accel_rate_hz: float = 10.0, range_deg_s: float,
                 start_timeout_s: float = 30.0) -> None:
        import multiprocessing

        self._polled(clock, rate_hz, temperature_rate_hz)
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe(duplex=False)
        self._child_stop = ctx.Event()
        self._proc = ctx.Process(target=_poll_in_child, args=(opener, (rate_hz, temperature_rate_hz, accel_rate_hz),
                                                              child, self._child_stop),
                                 name="gyrocompass gyro sampling", daemon=True)
        self._proc.start()
        child.close()
        try:
            if not self._conn.poll(start_timeout_s):
                raise DeviceError(f"the gyro's sampling process did not open the part within {start_timeout_s:g} s")
            hello = self._conn.recv()
        except (EOFError, OSError):
            hello = ("error", f"the gyro's sampling process ended before it opened the part (exit code "
                              f"{self._proc.exitcode}; a script that opens a hardware rig must keep its top level "
                              "under if __name__ == '__main__': the process is spawned and imports it)")
        except DeviceError:
            self._end_child()
            raise
        if hello[0] != "ready":
            self._end_child()
            raise DeviceError(hello[1] if len(hello) > 1 else "the gyro's sampling process failed")
        self._part_info, self.has_accelerometer = hello[1], bool(hello[2])
        self._start_acquisition(rate_hz, range_deg_s, "gyro sampling reader", read_clock=clock)

    def _loop(self) -> None:
        try:
            while True:
                if not self._conn.poll(0.1):
                    if self._stop.is_set():
                        return
                    if not self._proc.is_alive():
                        raise DeviceError(f"the gyro's sampling process died (exit code {self._proc.exitcode})")
                    continue
                msg = self._conn.recv()
                if msg[0] == "data":
                    _, ts, rs, fs, temps, accels, counts = msg
                    for t, r, f in zip(ts, rs, fs):
                        self.rate(t, r, f)
                    for t, c in temps:
                        self.temperature(t, c)
                    for t, x, y, z in accels:
                        self.accel(t, x, y, z)
                    for what, n in counts.items():
                        self.count(what, n)
                elif msg[0] == "error":
                    raise DeviceError(msg[1])
                else:
                    return
        except DeviceError as exc:
            self.buffer.fail(str(exc))
        except (EOFError, OSError):
            if not self._stop.is_set():
                self.buffer.fail("the gyro's sampling process closed its pipe")

    def _part_description(self) -> dict[str, Any]:
        return {**self._part_info, "sampling": "a process of its own"}

    def close(self) -> None:
        """Stop the sampling process (the part is closed there) and the reader; idempotent."""
        if not self._stop.is_set():
            self._child_stop.set()
            self._proc.join(timeout=3.0)
            self._stop.set()
            self._thread.join(timeout=3.0)
            self._end_child()

    def _end_child(self) -> None:
        self._child_stop.set()
        if self._proc.is_alive():
            self._proc.join(timeout=3.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=2.0)
        try:
            self._conn.close()
        except OSError:
            pass
