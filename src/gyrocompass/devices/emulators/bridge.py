"""An emulated microcontroller bridge on a pseudo-terminal: an emulated SCC1300-D02
(:mod:`.scc1300`) sampled on a timer, its frames streamed as the reference firmware streams
them (:mod:`gyrocompass.devices.hardware.bridge_protocol`).

It answers as version 2 of the firmware does: the identity line says ``t_bits=32`` and the
outcome of the part's start-up (TN92's STATUS reads, with a soft reset while LOOPF_OK stays low),
``S`` answers a status line, and the time stamps are a 32-bit microsecond count from
``t_start_us`` at ``G`` (set it near ``2**32`` to see the wrap).  The bridge's own clock runs
``clock_ppm`` fast against the host's (a crystal's error).  Link
faults, switched on at any time: ``drop_every`` (a frame is lost; its ``seq`` is skipped),
``duplicate_every`` (a frame is sent twice), ``corrupt_every`` (one byte of a frame is flipped),
and those of :class:`~.pty_device.PtyDevice` (silence, a pulled plug).
"""

from __future__ import annotations

import math
import time

from gyrocompass.devices.emulators.pty_device import PtyDevice
from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator
from gyrocompass.devices.hardware import bridge_protocol as bp
from gyrocompass.devices.hardware import scc1300_protocol as sp


class BridgeEmulator(PtyDevice):
    """See the module notes."""

    #: the frames made in bursts of about five at 1 kHz (USB delivers a full-speed CDC stream in
    #: 1-ms frames, and a busy host reads it in larger pieces still): 200 wakeups a second where
    #: the other devices' 2 ms make 500; a streaming lab 8 % of a core instead of 13 %
    tick_s = 0.005

    def __init__(self, part: SCC1300Emulator | None = None, *, rate_hz: float = 1000.0, temperature_rate_hz: float = 2.0,
                 accel_rate_hz: float = 10.0, clock_ppm: float = 30.0, t_start_us: int = 0) -> None:
        self.part = part or SCC1300Emulator()
        self.rate_hz, self.temperature_rate_hz, self.accel_rate_hz = rate_hz, temperature_rate_hz, accel_rate_hz
        self.clock_ppm = clock_ppm
        self.streaming = False
        self.drop_every = self.duplicate_every = self.corrupt_every = 0
        self.frames_made = 0
        self._boot = time.monotonic()
        self.t_start_us = int(t_start_us)
        self.startup, self.status_word, self.resets = "not run", 0, 0
        self._start: float | None = None
        self._temp_word = sp.with_parity(0)
        self._accel = (0, 0, 0)
        super().__init__()

    def on_bytes(self, data: bytes) -> None:
        """Parse and answer what the driver sent."""
        for b in data:
            c = bytes([b])
            if c == bp.IDENTIFY:
                if self.startup == "not run":
                    self._start_up()
                self.send(f"{bp.IDENT_PREFIX} 2 scc1300-d02 rate_hz={self.rate_hz:g} "
                          f"temperature_rate_hz={self.temperature_rate_hz:g} t_bits=32 startup={self.startup} "
                          f"status_word={self.status_word:#06x} resets={self.resets}\n".encode())
            elif c == b"S":
                self.send(f"gyrocompass-bridge-status startup={self.startup} status_word={self.status_word:#06x} "
                          f"resets={self.resets} frames={self.frames_made}\n".encode())
            elif c == bp.GO and not self.streaming:
                self.streaming, self._start = True, time.monotonic()
                self.frames_made = 0
            elif c == bp.HALT:
                self.streaming = False

    def _start_up(self) -> None:
        """TN92's start-up against the part, as the firmware runs it (no 800 ms wait: the part's
        power-up is the emulator's own)."""
        ok = False
        for attempt in range(3):
            self.part.exchange(sp.gyro_frame(sp.STATUS))
            word = sp.split_frame(self.part.exchange(sp.gyro_frame(sp.STATUS)))[1]
            if not word & sp.S_OK_BIT:
                word = sp.split_frame(self.part.exchange(sp.gyro_frame(sp.STATUS)))[1]
            self.status_word = word
            if word & sp.S_OK_BIT and word & sp.LOOPF_OK_BIT and sp.parity_ok(word):
                ok = True
                break
            if attempt < 2:
                self.part.exchange(sp.gyro_frame(sp.IC_ID, write_data=sp.SOFT_RESET))
                self.resets += 1
                time.sleep(min(self.part.startup_s, 1.0))  # the firmware waits out the power-up
        self.startup = "ok" if ok else "failed"

    def tick(self, now_s: float) -> None:
        """Advance the device to ``now_s``."""
        if not self.streaming or self._start is None:
            return
        due = math.floor((now_s - self._start) * self.rate_hz) + 1
        while self.frames_made < due:
            k = self.frames_made
            self.frames_made += 1
            t_sample = self._start + k / self.rate_hz
            # the part read at the sample's own time: a thread that ran late catches up on what the
            # part measured then, as the firmware's timer would have sampled it
            status, rate = sp.split_frame(self.part.exchange(sp.gyro_frame(sp.RATE_X), t_sample))
            fresh = 0
            if k % max(1, round(self.rate_hz / self.temperature_rate_hz)) == 0:
                self._temp_word = sp.split_frame(self.part.exchange(sp.gyro_frame(sp.TEMP), t_sample))[1]
                fresh |= bp.FRESH_TEMP
            if k % max(1, round(self.rate_hz / self.accel_rate_hz)) == 0:
                regs = [self.part.exchange_accel(sp.accel_frame(sp.ACC_X_LSB + i), t_sample)[1] for i in range(6)]
                self._accel = tuple(sp.accel_axis(regs[2 * i], regs[2 * i + 1]) for i in range(3))  # type: ignore[assignment]
                fresh |= bp.FRESH_ACCEL
            t_us = self.t_start_us + round((t_sample - self._start) * 1e6 * (1 + self.clock_ppm * 1e-6))
            frame = bp.encode_frame(bp.BridgeFrame(k & 0xFFFF, t_us, status, rate, self._temp_word, fresh, self._accel))
            n = k + 1
            if self.drop_every and n % self.drop_every == 0:
                continue
            if self.corrupt_every and n % self.corrupt_every == 0:
                frame = frame[:9] + bytes([frame[9] ^ 0x10]) + frame[10:]
            self.send(frame)
            if self.duplicate_every and n % self.duplicate_every == 0:
                self.send(frame)
