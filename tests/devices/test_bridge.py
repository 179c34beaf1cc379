"""The microcontroller bridge: the frame codec (the reference firmware's encoder against the
host's decoder), and the host driver against the emulated bridge on a pty, with dropped,
duplicated and corrupted frames counted, never passed on."""

from __future__ import annotations

import importlib.util
import math
import random
import time
from pathlib import Path

import numpy as np
import pytest

from gyrocompass.devices.emulators.bridge import BridgeEmulator
from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator
from gyrocompass.devices.hardware import bridge_protocol as bp
from gyrocompass.devices.hardware import scc1300_protocol as sp
from gyrocompass.devices.hardware.acquisition import HardwareClock
from gyrocompass.devices.hardware.bridge import BridgeGyro
from gyrocompass.devices.interfaces import DeviceError

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware" / "bridge_rp2040" / "main.py"


def _firmware():
    spec = importlib.util.spec_from_file_location("bridge_firmware", FIRMWARE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # off the board: defines the encoder only
    return mod


def test_crc_is_ccitt_false():
    assert bp.crc16(b"123456789") == 0x29B1  # the catalogue's check value of CRC-16/CCITT-FALSE
    assert _firmware().crc16(b"123456789") == 0x29B1


def test_firmware_frames_decode_on_the_host():
    fw = _firmware()
    rng = random.Random(3)
    items = [(k, rng.randrange(2**32), rng.randrange(2**16), rng.randrange(2**16), rng.randrange(2**16), rng.randrange(4),
              rng.randrange(-32768, 32768), rng.randrange(-32768, 32768), rng.randrange(-32768, 32768)) for k in range(50)]
    stream = b"".join(fw.encode(*it) for it in items)
    assert len(stream) == 50 * bp.FRAME_SIZE
    frames = bp.FrameDecoder().feed(stream)
    assert [(f.seq, f.t_us, f.status, f.rate, f.temp, f.fresh, *f.accel) for f in frames] == items
    # and the host's encoder writes the same bytes
    assert bp.encode_frame(frames[7]) == fw.encode(*items[7])
    # the firmware's frames for the part match the host's protocol module
    assert fw.gyro_frame(sp.RATE_X) == sp.gyro_frame(sp.RATE_X) and fw.gyro_frame(sp.TEMP) == sp.gyro_frame(sp.TEMP)
    assert fw.accel_frame(sp.ACC_X_LSB) == sp.accel_frame(sp.ACC_X_LSB)


def test_decoder_resynchronises_after_noise_and_damage():
    frames = [bp.encode_frame(bp.BridgeFrame(k, 1000 * k, 0x0006, sp.encode_rate_word(k), 1, 0, (0, 0, 0))) for k in range(20)]
    damaged = list(frames)
    damaged[5] = damaged[5][:12] + bytes([damaged[5][12] ^ 0xFF]) + damaged[5][13:]
    stream = b"\x00\xa5garbage" + b"".join(damaged[:10]) + b"\xa5" + b"".join(damaged[10:])
    dec = bp.FrameDecoder()
    got = []
    for i in range(0, len(stream), 7):  # arriving in odd pieces
        got += dec.feed(stream[i:i + 7])
    assert [f.seq for f in got] == [k for k in range(20) if k != 5]
    assert dec.crc_failures >= 1


@pytest.fixture
def bridge():
    part = SCC1300Emulator(rate_deg_s=lambda t: 0.5, temperature_c=lambda t: 30.0, powered_at_s=0.0, startup_s=0.0)
    with BridgeEmulator(part, rate_hz=1000.0) as emu:
        yield emu


def test_stream_at_one_kilohertz_with_faults_counted(bridge):
    bridge.drop_every, bridge.duplicate_every, bridge.corrupt_every = 50, 70, 110
    bridge.part.parity_every = 201  # not a multiple of the dropped ones
    g = BridgeGyro.open(bridge.port, HardwareClock())
    time.sleep(1.5)
    b = g.read()
    g.close()
    st = g.acquisition()
    # the link faults the emulator made up to the last frame the host took, by its rules
    last = st["samples"] + st["dropped_frames"]  # frames 1..last were made before the host stopped
    ks = range(1, last + 1)
    dropped = sum(1 for k in ks if k % 50 == 0 or k % 110 == 0)  # dropped, or lost to a broken CRC
    duplicated = sum(1 for k in ks if k % 70 == 0 and k % 50 and k % 110)
    assert abs(st["dropped_frames"] - dropped) <= 1 and abs(st["duplicated_frames"] - duplicated) <= 1
    assert st["crc_failures"] >= sum(1 for k in ks if k % 110 == 0 and k % 50)
    assert last >= 1000  # about a second and a half at 1 kHz
    # no duplicate passed on, time stamps increase, evenly spaced by the bridge's timer
    assert np.all(np.diff(b.time_s) > 0)
    dt = np.diff(b.time_s)
    assert np.median(dt) == pytest.approx(1e-3, rel=0.01)
    # the rate as sent, temperature at 2 Hz, parity faults flagged (and only those)
    good = b.flags == 0
    assert np.allclose(b.rate_deg_s[good], 0.5) and b.temperature_c.size >= 2
    assert 0 < np.count_nonzero(~good) <= last // 201 + 1
    assert st["flagged"] == {"parity error": int(np.count_nonzero(~good))}


def test_clock_drift_is_followed(bridge):
    bridge.clock_ppm = 500.0  # a bad crystal: half a millisecond a second
    clock = HardwareClock()
    g = BridgeGyro.open(bridge.port, clock)
    time.sleep(3.0)
    # the last samples sit within a few ms of when they arrived, not drifted by the crystal.  On a
    # loaded machine the emulator's thread can fall behind for a while (its frames then arrive in
    # a burst, stamped when they were made): read until it has caught up, for up to 10 s
    lag = []
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        b = g.read()
        now = clock.now_s()
        if b.n:
            lag.append(now - b.time_s[-1])
            if lag[-1] < 0.05:
                break
        time.sleep(0.1)
    g.close()
    assert lag and lag[-1] < 0.05, lag[-5:]


def test_not_a_bridge_and_a_bridge_that_stops():
    from gyrocompass.devices.emulators.vxm import VXMEmulator

    with VXMEmulator() as other:
        with pytest.raises(DeviceError, match="no answer to I|not 'gyrocompass-bridge"):
            BridgeGyro.open(other.port, HardwareClock(), timeout_s=0.5)
    part = SCC1300Emulator(powered_at_s=0.0, startup_s=0.0)
    with BridgeEmulator(part) as emu:
        g = BridgeGyro.open(emu.port, HardwareClock())
        time.sleep(0.3)
        first = g.read()
        assert first.n > 100
        emu.vanish()
        time.sleep(0.3)
        with pytest.raises(DeviceError, match="vanished|no frame"):
            for _ in range(50):
                g.read()
                time.sleep(0.1)
        g.close()


def test_the_32_bit_stamps_wrap_without_a_gap():
    """The bridge's count starts half a second before 2**32: the host streams across the wrap
    with no gap and no step in the time stamps."""
    part = SCC1300Emulator(rate_deg_s=lambda t: 0.5, powered_at_s=0.0, startup_s=0.0)
    with BridgeEmulator(part, rate_hz=1000.0, t_start_us=(1 << 32) - 500_000) as emu:
        g = BridgeGyro.open(emu.port, HardwareClock())
        time.sleep(1.5)
        b = g.read()
        g.close()
    st = g.acquisition()
    assert b.n > 1000 and st["gaps"] == 0 and st.get("dropped_frames", 0) == 0
    dt = np.diff(b.time_s)
    assert dt.min() > 0 and dt.max() < 2e-3 and np.median(dt) == pytest.approx(1e-3, rel=0.01)
    assert "t_bits=32" in g.identity and "startup=ok" in g.identity


def test_a_part_that_fails_its_start_up_is_one_line():
    part = SCC1300Emulator(powered_at_s=0.0, startup_s=0.0)
    part.dead = True  # MISO stuck high: the STATUS word's parity fails every time
    with BridgeEmulator(part) as emu:
        with pytest.raises(DeviceError) as info:
            BridgeGyro.open(emu.port, HardwareClock())
    msg = str(info.value)
    assert "start-up failed" in msg and "after 2 soft resets" in msg and "\n" not in msg


def test_the_clock_mapping_keeps_the_devices_spacing_under_a_loaded_host():
    """Device stamps 1 ms apart delivered by a host that is descheduled now and then (deliveries
    late by up to 300 ms, in bursts): the mapped stamps keep the device's spacing within the
    mapper's slew (0.5 %: an Allan tau off by as much, an ARW by a quarter of it).  A mapping that jumped to each new fastest delivery squeezed samples
    a microsecond apart and left false gaps (seen in make test as a 26 % low ARW)."""
    from gyrocompass.devices.hardware.acquisition import ClockMapper

    rng = np.random.default_rng(2)
    m = ClockMapper(2.0)
    mapped = []
    late = 0.0
    for k in range(20_000):
        device = 1.0 + k * 1e-3
        if k % 500 == 0:  # the host thread is not scheduled for a while, then catches up
            late = float(rng.uniform(0.0, 0.3))
        late = max(0.0, late - 2e-3)
        arrival = device + 0.0005 + late + float(rng.exponential(2e-4))
        m.observe(arrival, device)
        mapped.append(m.host_s(device))
    dt = np.diff(mapped)
    assert dt.min() > 1e-3 * (1 - 5.1e-3) and dt.max() < 1e-3 * (1 + 5.1e-3), (dt.min(), dt.max())
    # and it still sits on the host's clock: a start that came late is worked off at the slew
    # (5 ms a second), to within the fastest delivery's delay
    assert abs(mapped[-1] - (1.0 + 19_999e-3)) < 0.01


def test_the_clock_mapping_takes_the_smallest_offset_of_its_window():
    """The mapper's target is the smallest (arrival - device time) over the last window_s of
    arrivals: worked out here over every offset kept, for arrivals in bursts, repeats and gaps
    longer than the window, the mapper's stamps are those of that definition, to the bit."""
    from gyrocompass.devices.hardware.acquisition import ClockMapper

    rng = np.random.default_rng(5)
    m = ClockMapper(0.5)
    seen: list[tuple[float, float]] = []
    offset, last, last_device = None, -math.inf, None
    arrival = 0.0
    for k in range(5_000):
        device = k * 1e-3
        arrival = max(arrival, device) + float(rng.choice([0.0, 1e-4, 3e-3, 0.7], p=[0.3, 0.5, 0.19, 0.01]))
        m.observe(arrival, device)
        seen.append((arrival, arrival - device))
        target = min(o for a, o in seen if a >= arrival - 0.5)
        if offset is None:
            offset = target
        else:
            step = 5e-3 * max(device - last_device, 0.0)
            offset += min(max(target - offset, -step), step)
        last_device = device
        last = max(device + offset, last + 1e-6)
        assert m.host_s(device) == last, k


def test_a_read_hands_over_only_the_samples_stamped_up_to_now():
    # a mapped device stamp may lie a few ms after the host's now while the mapper works off a
    # late start (the slew keeps the spacing); such a sample waits for the next read, so that no
    # read returns the future (the Gyro contract)
    from gyrocompass.devices.hardware.acquisition import SampleBuffer

    buf = SampleBuffer()
    for t in (1.0, 2.0, 3.0):
        buf.add_rate(t, 0.1, 0)
        buf.add_temperature(t + 0.5, 25.0)
    first = buf.take(2.2)
    assert first.time_s.tolist() == [1.0, 2.0] and first.temp_time_s.tolist() == [1.5]
    rest = buf.take()
    assert rest.time_s.tolist() == [3.0] and rest.temp_time_s.tolist() == [2.5, 3.5]


@pytest.mark.parametrize("device", ["bridge", "serial-lines"])
def test_a_resumed_runs_clock_jump_moves_the_stamps_with_it(bridge, device):
    # a resume continues the session's time line: the rig's clock jumps forward by the time
    # already recorded (HardwareRig.load_state_dict).  The stamps of a self-stamping gyro must
    # jump with it at once; mapped on the rig's clock they slewed into it at 0.5 % a second, and
    # a resumed session's samples sat 3 s (here: 600 s) behind its moves
    from gyrocompass.devices.emulators.serial_lines import LineGyroEmulator
    from gyrocompass.devices.hardware.serial_lines import SerialLinesGyro

    clock = HardwareClock()
    emu = None
    if device == "bridge":
        g = BridgeGyro.open(bridge.port, clock)
    else:
        emu = LineGyroEmulator(lambda t: 0.1, rate_hz=200.0)
        g = SerialLinesGyro.open(emu.port, clock, rate_hz=200.0, columns=("t_s", "rate_deg_s", "temperature_c"))
    try:
        time.sleep(1.0)
        g.read()
        clock._origin -= 600.0  # what load_state_dict does for a run 600 s further on
        lag = []
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:  # as above: a loaded machine's emulator may lag a while
            time.sleep(0.2)
            b = g.read()
            if b.n:
                lag.append(clock.now_s() - b.time_s[-1])
                if abs(lag[-1]) < 0.1:
                    break
        assert lag and abs(lag[-1]) < 0.1, lag[-5:]
        assert g.acquisition()["gaps"] == 0  # the jump is the clock's, not a gap in the stream
    finally:
        g.close()
        if emu is not None:
            emu.close()
