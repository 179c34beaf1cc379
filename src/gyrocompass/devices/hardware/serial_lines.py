"""A generic serial gyro: one text line a sample, from a user's own sensor and firmware.

Each line holds numbers separated by commas, semicolons or blanks, in the order the rig file's
``columns`` names them, from ``t_s`` (the device's own time stamp, s; optional), ``rate_deg_s``
(required), ``temperature_c`` and ``flags`` (optional; non-zero marks the sample bad).  Without
``t_s`` a sample is stamped with its arrival on the host.  A line that does not parse is counted
(``malformed_lines``) and skipped; a non-finite rate is recorded flagged, never averaged.
"""

from __future__ import annotations

import math
import re
import time
from typing import Any

from gyrocompass.core.records.samples import FLAG_SENSOR_FAULT
from gyrocompass.devices.hardware.acquisition import ClockMapper, HardwareClock, ThreadedGyro
from gyrocompass.devices.hardware.serial_link import Link, on_port
from gyrocompass.devices.interfaces import DeviceError

COLUMNS = ("t_s", "rate_deg_s", "temperature_c", "flags")
_SPLIT = re.compile(r"[,;\s]+")


class SerialLinesGyro(ThreadedGyro):
    """A :class:`~gyrocompass.devices.interfaces.Gyro` reading lines (see the module notes) from a
    :class:`~gyrocompass.devices.hardware.serial_link.Link` (:meth:`open` opens a serial port)."""

    @classmethod
    def open(cls, port: str, clock: HardwareClock, *, baud: int = 115200, timeout_s: float = 2.0,
             **options: Any) -> SerialLinesGyro:
        """The gyro on a serial port at ``baud``; ``options`` as the class takes them."""
        return on_port(lambda link: cls(link, clock, **options), port, baud, what="serial gyro", timeout_s=timeout_s)

    def __init__(self, link: Link, clock: HardwareClock, *, rate_hz: float, columns: tuple[str, ...] = ("rate_deg_s",),
                 range_deg_s: float = math.inf) -> None:
        bad = [c for c in columns if c not in COLUMNS]
        if bad or "rate_deg_s" not in columns or len(set(columns)) != len(columns):
            raise ValueError(f"columns={list(columns)}: each of {', '.join(COLUMNS)} at most once, rate_deg_s among them")
        if not rate_hz > 0:
            raise ValueError(f"rate_hz={rate_hz} must be > 0")
        self.port, self.clock, self.columns = link.port, clock, tuple(columns)
        self._idx = {c: i for i, c in enumerate(columns)}
        self._link = link
        self._clock_map = ClockMapper()
        self._start_acquisition(rate_hz, range_deg_s if math.isfinite(range_deg_s) else None, "serial gyro acquisition",
                                read_clock=clock)

    def parse(self, line: str) -> tuple[float | None, float, float | None, int] | None:
        """(device time or None, rate, temperature or None, flags) of a line, or None if malformed."""
        words = [w for w in _SPLIT.split(line.strip()) if w]
        if len(words) != len(self.columns):
            return None
        try:
            values = [float(w) for w in words]
        except ValueError:
            return None
        get = lambda c: values[self._idx[c]] if c in self._idx else None  # noqa: E731
        rate = get("rate_deg_s")
        assert rate is not None
        flags = int(get("flags") or 0)
        if not math.isfinite(rate):
            flags |= FLAG_SENSOR_FAULT
        return get("t_s"), rate, get("temperature_c"), flags

    def _loop(self) -> None:
        last = time.monotonic()
        try:
            while not self._stop.is_set():
                try:
                    raw = self._link.read_until(b"\n", asked="a sample line", timeout_s=0.2)
                except DeviceError as exc:
                    if "no answer" not in str(exc):
                        raise
                    if time.monotonic() - last > 2.0:
                        raise DeviceError(f"serial gyro on {self.port}: no line for 2 s") from None
                    continue
                last = time.monotonic()
                parsed = self.parse(raw.decode(errors="replace"))
                if parsed is None:
                    self.stats.count("malformed_lines")
                    continue
                dev_t, rate, temp, flags = parsed
                if dev_t is not None:
                    # mapped on the monotonic clock, then put on the rig's as it is handed over (a
                    # resumed run's clock jump moves every later stamp with it; see the bridge)
                    self._clock_map.observe(last, dev_t)
                    t_mono = self._clock_map.host_s(dev_t)
                else:
                    t_mono = last
                t = self.clock.to_rig(t_mono)
                self.buffer.add_rate(t, rate if math.isfinite(rate) else 0.0, flags)
                self.stats.add(t_mono, flags)  # the stream's regularity, on a clock that does not jump
                if temp is not None and math.isfinite(temp):
                    self.buffer.add_temperature(t, temp)
        except DeviceError as exc:
            self.buffer.fail(str(exc))

    def describe(self) -> dict[str, Any]:
        """The port, the columns and the stated rate."""
        return {"kind": "serial-lines", "port": self.port, "columns": list(self.columns), "rate_hz": self._rate_hz}

    def _release(self) -> None:
        self._link.close()
