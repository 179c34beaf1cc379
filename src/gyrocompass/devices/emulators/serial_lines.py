"""An emulated line-oriented serial gyro: a user's own sensor and firmware printing one line a
sample (``t_s,rate_deg_s,temperature_c`` by default), on a pseudo-terminal.  ``bad_every`` makes
every n-th line unreadable (line noise)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from gyrocompass.devices.emulators.pty_device import PtyDevice


class LineGyroEmulator(PtyDevice):
    """See the module notes; ``rate_deg_s(t)`` gives the rate at the device's time ``t``."""

    def __init__(self, rate_deg_s: Callable[[float], float] = lambda t: 0.0, *, rate_hz: float = 100.0,
                 with_time: bool = True, temperature_c: float = 24.5) -> None:
        self.rate_deg_s, self.rate_hz, self.with_time, self.temperature_c = rate_deg_s, rate_hz, with_time, temperature_c
        self.bad_every = 0
        self.lines = 0
        self._start = time.monotonic()
        super().__init__()

    def on_bytes(self, data: bytes) -> None:
        """It takes no commands."""

    def tick(self, now_s: float) -> None:
        """Print the lines due by ``now_s``."""
        due = math.floor((now_s - self._start) * self.rate_hz)
        while self.lines < due:
            self.lines += 1
            t = self.lines / self.rate_hz
            if self.bad_every and self.lines % self.bad_every == 0:
                self.send(b"#?%\x00 garbled\n")
                continue
            text = f"{t:.6f},{self.rate_deg_s(t):.6f},{self.temperature_c:.2f}\n" if self.with_time else \
                f"{self.rate_deg_s(t):.6f},{self.temperature_c:.2f}\n"
            self.send(text.encode())
