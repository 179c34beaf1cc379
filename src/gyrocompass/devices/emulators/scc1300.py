"""An emulated SCC1300-D02 at the SPI-frame level: it answers 4-byte gyro frames and 2-byte
accelerometer frames as the part does (:mod:`~gyrocompass.devices.hardware.scc1300_protocol`).

What it measures comes from callables of the host's monotonic time: ``rate_deg_s(t)``,
``temperature_c(t)`` and ``accel_g(t)`` (three axes), so a test or the end-to-end emulated rig can
feed it from the simulator at the emulated stage's angle.  Faults, switched on at any time:

- ``parity_every``: every n-th rate frame comes back with a broken parity bit;
- ``s_ok_fail_every``: every n-th rate word has S_OK low;
- ``loop_unlocked``: LOOPF_OK reads low until a soft reset (writing bit 1 of IC_ID);
- ``dead``: MISO stays at 0xFF (a part not powered or not selected).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from gyrocompass.devices.hardware import scc1300_protocol as p


class SCC1300Emulator:
    """See the module notes; :meth:`exchange` is the gyro port, :meth:`exchange_accel` the
    accelerometer port."""

    def __init__(self, rate_deg_s: Callable[[float], float] = lambda t: 0.0,
                 temperature_c: Callable[[float], float] = lambda t: 25.0,
                 accel_g: Callable[[float], tuple[float, float, float]] = lambda t: (0.0, 0.0, 1.0), *,
                 lsb_per_deg_s: float = p.D02_LSB_PER_DEG_S, powered_at_s: float | None = None,
                 startup_s: float = 0.8) -> None:
        self.rate_deg_s, self.temperature_c, self.accel_g = rate_deg_s, temperature_c, accel_g
        self.lsb_per_deg_s = lsb_per_deg_s
        self.startup_s = startup_s
        self.powered_at_s = time.monotonic() if powered_at_s is None else powered_at_s
        self.parity_every = 0
        self.s_ok_fail_every = 0
        self.loop_unlocked = False
        self.dead = False
        self.resets = 0
        self.frames = 0
        self.bad_commands = 0
        self._rate_frames = 0
        self._latched: tuple[float, float, float] | None = None
        self._acc_regs = bytearray(64)
        self._acc_regs[p.ACC_ID] = 0x14

    def _status_word(self) -> int:
        ok = time.monotonic() - self.powered_at_s >= self.startup_s  # the 800 ms power-up
        bits = (p.S_OK_BIT if ok else 0) | (0 if self.loop_unlocked else p.LOOPF_OK_BIT)
        return p.with_parity(bits)

    def exchange(self, mosi: bytes, at_s: float | None = None) -> bytes:
        """One gyro frame: 4 bytes in, 4 bytes out; what it measures is taken at host time
        ``at_s`` (now when None: a sampling timer that ran late still samples at its tick)."""
        if len(mosi) != 4:
            raise ValueError(f"the gyro frame is 32 bits under one chip select, got {len(mosi)} bytes")
        self.frames += 1
        if self.dead:
            return b"\xff\xff\xff\xff"
        cmd = int.from_bytes(mosi[:2], "big")
        status = self._status_word()
        if not p.parity_ok(cmd) or cmd & 0b10:
            self.bad_commands += 1
            return status.to_bytes(2, "big") + b"\x00\x00"  # an even-parity answer: the host sees the error
        address, write = cmd >> 3, bool(cmd & 0b100)
        now = time.monotonic() if at_s is None else at_s
        if write:
            data = int.from_bytes(mosi[2:], "big") >> 1
            if address == p.IC_ID and data & p.SOFT_RESET:
                self.resets += 1
                self.loop_unlocked = False
                self.powered_at_s = now
            return status.to_bytes(2, "big") + b"\x00\x01"
        if address == p.RATE_X:
            self._rate_frames += 1
            k = self._rate_frames
            s_ok = not (self.s_ok_fail_every and k % self.s_ok_fail_every == 0) and bool(status & p.S_OK_BIT)
            word = p.encode_rate_word(round(self.rate_deg_s(now) * self.lsb_per_deg_s), s_ok=s_ok)
            if self.parity_every and k % self.parity_every == 0:
                word ^= 1
        elif address == p.STATUS:
            word = status
        elif address == p.TEMP:
            word = p.encode_temperature_word(self.temperature_c(now))
        elif address == p.IC_ID:
            word = p.with_parity(0x0B << 1)
        else:
            word = p.with_parity(0)
        return status.to_bytes(2, "big") + word.to_bytes(2, "big")

    def exchange_accel(self, mosi: bytes, at_s: float | None = None) -> bytes:
        """One accelerometer frame: address byte and data byte in, two bytes out (the data in the
        second); the axes latched at host time ``at_s`` (now when None)."""
        if len(mosi) != 2:
            raise ValueError(f"the accelerometer frame is 2 bytes, got {len(mosi)}")
        if self.dead:
            return b"\xff\xff"
        head = mosi[0]
        if not p.parity_ok(head, bits=8):
            return b"\x00\x00"
        address, write = head >> 2, bool(head & 0b10)
        if write:
            self._acc_regs[address] = mosi[1]
            return b"\x00\x00"
        if p.ACC_X_LSB <= address <= p.ACC_X_LSB + 5:
            if address == p.ACC_X_LSB or self._latched is None:
                self._latched = self.accel_g(time.monotonic() if at_s is None else at_s)  # X LSB latches all three
            g = self._latched
            axis = (address - p.ACC_X_LSB) // 2
            v = max(-32768, min(32767, round(g[axis] * p.D02_ACC_LSB_PER_G))) & 0xFFFF
            return bytes([0, v & 0xFF if (address - p.ACC_X_LSB) % 2 == 0 else v >> 8])
        return bytes([0, self._acc_regs[address]])
