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


def test_a_late_bridge_thread_samples_the_table_where_it_was_at_each_samples_time():
    # The other end of the same race, in the emulated lab: its bridge's thread starved (here: held
    # while the table makes a half turn), then catching up.  What it catches up on must be what
    # the part measured at each sample's time, as a part sampled on the firmware's timer does:
    # before, every late sample read the table where the turn had left it.  Seen through the
    # part's accelerometer: the table's axis leans 5 deg toward north and the sensing axis points
    # north at the stage zero.
    from gyrocompass.devices.emulators.lab import STEPS_PER_DEG, EmulatedLab

    # the specific force along the sensing axis from vectors, east-north-up: the axis's lean turns
    # the table's frame about east by -5 deg (its vertical then leans toward north); +1 g up
    t = np.radians(5.0)
    lean = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(t), np.sin(t)], [0.0, -np.sin(t), np.cos(t)]])
    assert np.allclose(lean @ [0.0, 0.0, 1.0], [0.0, np.sin(t), np.cos(t)])
    up = np.array([0.0, 0.0, 1.0])
    at_zero, at_half_turn = up @ (lean @ [0.0, 1.0, 0.0]), up @ (lean @ [0.0, -1.0, 0.0])  # -0.087, +0.087 g

    with EmulatedLab(heading_of_zero_deg=0.0, stage_tilt_deg=5.0, stage_tilt_azimuth_deg=0.0, time_scale=20.0) as lab:
        frames: list[bytes] = []
        lab.bridge.send = frames.append  # every frame the bridge makes, as it makes it
        with lab.bridge._lock:
            lab.bridge.on_bytes(bp.GO)
            start = lab.bridge._start
        time.sleep(0.3)
        with lab.bridge._lock:  # the bridge's thread takes no sample from here until released
            held = time.monotonic()
            time.sleep(0.8)
            with lab.vxm._lock:
                lab.vxm._start(lab.vxm.position - 180.0 * STEPS_PER_DEG)  # a half turn
                turn_started = time.monotonic()
            deadline = time.monotonic() + 20.0
            while lab.vxm._motion is not None and time.monotonic() < deadline:
                time.sleep(0.01)
            turned = time.monotonic()
            time.sleep(0.5)
        time.sleep(0.3)  # caught up
        with lab.bridge._lock:
            lab.bridge.on_bytes(bp.HALT)
    assert turned - turn_started < 10.0
    decoded = [f for f in bp.FrameDecoder().feed(b"".join(frames)) if f.fresh & bp.FRESH_ACCEL]
    stamp = np.array([start + f.t_us * 1e-6 for f in decoded])
    along = np.array([f.accel[0] / sp.D02_ACC_LSB_PER_G for f in decoded])
    late = along[(stamp > held) & (stamp < turn_started - 0.05)]  # taken late, stamped before the turn
    after = along[stamp > turned + 0.05]
    assert late.size >= 5 and after.size >= 5
    np.testing.assert_allclose(late, at_zero, atol=0.005)
    np.testing.assert_allclose(after, at_half_turn, atol=0.005)
