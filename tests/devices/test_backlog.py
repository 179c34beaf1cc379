"""A stream that reaches the host late: the bridge's frames held up 400 ms in the transport
around each read (a loaded host reads its port late; the USB and pty buffers hold what the
device sent meanwhile).  A read at the host's now must hand over every sample the device took up
to that now, however late it arrives, so that a dwell's block holds the dwell's last samples:
before, they went to the next block (the move), and a 5-s static recording on a loaded machine
kept 4710 of its 5000 samples."""

from __future__ import annotations

import threading
import time

import numpy as np

from gyrocompass.devices.hardware import bridge_protocol as bp
from gyrocompass.devices.hardware import scc1300_protocol as sp
from gyrocompass.devices.hardware.acquisition import BACKLOG_WAIT_S, HardwareClock
from gyrocompass.devices.hardware.bridge import BridgeGyro

RATE_HZ = 1000.0


class LateLink:
    """A bridge on a transport that delivers each frame a millisecond after the device took its
    sample, but nothing while it is held up (before ``held_until``, monotonic), then all that
    came meanwhile; the device's clock is this host's monotonic clock from the GO."""

    port = "late-transport"
    timeout_s = 2.0

    def __init__(self) -> None:
        self._reply = b""
        self._go: float | None = None
        self._sent = 0
        self._lock = threading.Lock()
        self.held_until = 0.0

    def is_open(self) -> bool:
        return True

    def write(self, data: bytes) -> None:
        with self._lock:
            if data == bp.IDENTIFY:
                self._reply += (f"{bp.IDENT_PREFIX} 2 scc1300-d02 rate_hz={RATE_HZ:g} temperature_rate_hz=2 "
                                "t_bits=32 startup=ok status_word=0x0006 resets=0\n").encode()
            elif data == bp.GO:
                self._go = time.monotonic()

    def _due(self) -> bytes:
        """The frames the transport lets through now."""
        now = time.monotonic()
        if self._go is None or now < self.held_until:
            return b""
        due = int((now - 1e-3 - self._go) * RATE_HZ) + 1
        out = []
        while self._sent < due:
            k = self._sent
            self._sent += 1
            out.append(bp.encode_frame(bp.BridgeFrame(k & 0xFFFF, round(k * 1e6 / RATE_HZ), 0x0006,
                                                      sp.encode_rate_word(100), sp.with_parity(0), 0, (0, 0, 0))))
        return b"".join(out)

    def read_some(self, timeout_s: float) -> bytes:
        end = time.monotonic() + timeout_s
        while True:
            with self._lock:
                data, self._reply = self._reply + self._due(), b""
            if data or time.monotonic() >= end:
                return data
            time.sleep(0.002)

    def read_until(self, terminators: bytes, *, asked: str, timeout_s: float | None = None) -> bytes:
        with self._lock:
            line, self._reply = self._reply, b""
        return line

    def discard_input(self) -> bytes:
        with self._lock:
            dropped, self._reply = self._reply, b""
        return dropped

    def pause(self, seconds: float) -> None:
        time.sleep(seconds)

    def now_s(self) -> float:
        return time.monotonic()

    def close(self) -> None:
        pass


def test_a_read_waits_for_the_samples_still_in_the_transport():
    clock = HardwareClock()
    link = LateLink()
    gyro = BridgeGyro(link, clock)
    try:
        time.sleep(1.0)
        gyro.read()  # the stream's start: the mapper has the transport's delay by now
        blocks = []
        for _ in range(3):
            time.sleep(0.2)
            # held up from 300 ms before the read to 100 ms after it was asked
            link.held_until = time.monotonic() + 0.4
            time.sleep(0.3)
            asked = clock.now_s()
            blocks.append((asked, gyro.read(), clock.now_s()))
    finally:
        gyro.close()
    for asked, block, returned in blocks:
        # every sample the device took up to the read's now: the newest within a frame period
        # and the lag's jitter of it (the mapper puts the stamps on the host's clock within a few ms)
        assert block.n > 0
        assert asked - block.time_s[-1] < 0.02, (asked, block.time_s[-1])
        # the read waited for them, and no longer than its bound
        assert returned - asked < BACKLOG_WAIT_S + 0.5
    # consecutive blocks join without a gap: nothing was held back for the next
    for (_, a, _), (_, b, _) in zip(blocks, blocks[1:]):
        assert b.time_s[0] - a.time_s[-1] < 2.0 / RATE_HZ
    assert np.all(np.diff(np.concatenate([b.time_s for _, b, _ in blocks])) > 0)
