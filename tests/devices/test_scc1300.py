"""The SCC1300-D02 frames and driver: the frame format checked against the technical note's own
figures (parity, dummy word, word layout), the start-up sequence, and the flags per sample."""

from __future__ import annotations

import pytest

from gyrocompass.core.records.samples import FLAG_LOOP, FLAG_PARITY, FLAG_STATUS
from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator
from gyrocompass.devices.hardware import scc1300_protocol as p
from gyrocompass.devices.hardware.scc1300 import SCC1300
from gyrocompass.devices.hardware.spi import FunctionPort
from gyrocompass.devices.interfaces import DeviceError


def test_frames_follow_the_technical_note():
    # TN92: command = addr << 3 | rw << 2 | parity, odd parity over the word; the read dummy is 0x0001
    assert p.gyro_frame(p.RATE_X) == bytes([0x00, 0x01, 0x00, 0x01])  # 0x0000 has even parity: bit 0 set
    assert p.gyro_frame(p.STATUS) == bytes([0x00, 0x40, 0x00, 0x01])  # 0x0040: one bit set, odd already
    assert p.gyro_frame(p.TEMP) == bytes([0x00, 0x51, 0x00, 0x01])  # 0x0050 has two ones: parity bit set
    # a write of the soft-reset bit to IC_ID: rw bit set, data word = data << 1 | parity
    frame = p.gyro_frame(p.IC_ID, write_data=p.SOFT_RESET)
    assert frame[:2] == bytes([0x00, 0x3D])  # 0x07 << 3 | 1 << 2 = 0x3C has four ones: parity bit set
    assert int.from_bytes(frame[2:], "big") >> 1 == p.SOFT_RESET and p.parity_ok(int.from_bytes(frame[2:], "big"))
    for addr in range(32):
        assert p.parity_ok(p.gyro_command(addr))


def test_rate_word_layout():
    # 14-bit two's complement in bits 15..2, S_OK bit 1, parity bit 0; 50 LSB per deg/s
    word = p.encode_rate_word(-50)  # -1 deg/s
    assert (word >> 2) & 0x3FFF == (-50) & 0x3FFF and word & 0b10 and p.parity_ok(word)
    assert p.decode_rate_word(word) == (-50, True, True)
    assert p.decode_rate_word(0x7FFE | 0)[0] == 8191  # the 14-bit maximum
    assert p.decode_rate_word(0x8002 | 1)[0] == -8192
    assert p.decode_rate_word(word ^ 1)[2] is False


def test_accelerometer_frame():
    head, data = p.accel_frame(p.ACC_X_LSB)
    assert head >> 2 == p.ACC_X_LSB and not head & 0b10 and p.parity_ok(head, bits=8) and data == 0
    assert p.accel_axis(0x08, 0x07) == 1800  # 1 g on the D02
    assert p.accel_axis(0xF8, 0xF8) == -1800


def _part(**kw) -> tuple[SCC1300Emulator, SCC1300]:
    emu = SCC1300Emulator(rate_deg_s=lambda t: 1.234, temperature_c=lambda t: 31.5, accel_g=lambda t: (0.01, -0.02, 0.999),
                          powered_at_s=0.0, startup_s=0.0, **kw)
    return emu, SCC1300(FunctionPort(emu.exchange), FunctionPort(emu.exchange_accel))


def test_start_up_reads_rate_temperature_and_acceleration():
    emu, part = _part()
    part.start(power_up_s=0.0)
    rate, flags = part.read_rate()
    assert rate == pytest.approx(1.24) and flags == 0  # quantised to 1/50 deg/s
    assert part.read_temperature() == pytest.approx(31.5, abs=1 / 65)
    ax, ay, az = part.read_accel_g()
    assert (ax, ay, az) == pytest.approx((0.01, -0.02, 0.999), abs=1 / 1800)
    assert "unconfirmed" in part.describe()["temperature_scale"]


def test_a_locked_loop_needs_no_reset_an_unlocked_one_gets_one():
    emu, part = _part()
    part.start(power_up_s=0.0)
    assert emu.resets == 0
    emu, part = _part()
    emu.loop_unlocked = True
    part.start(power_up_s=0.0)
    assert emu.resets == 1 and part.soft_resets == 1


def test_an_absent_part_is_one_line():
    emu, part = _part()
    emu.dead = True
    with pytest.raises(DeviceError, match="no answer on SPI"):
        part.start(power_up_s=0.0)


def test_every_fault_is_flagged_per_sample():
    emu, part = _part()
    part.start(power_up_s=0.0)
    emu.parity_every, emu.s_ok_fail_every = 5, 7
    flags = [part.read_rate()[1] for _ in range(35)]
    assert [i + 1 for i, f in enumerate(flags) if f & FLAG_PARITY] == [5, 10, 15, 20, 25, 30, 35]
    assert [i + 1 for i, f in enumerate(flags) if f & FLAG_STATUS] == [7, 14, 21, 28, 35]
    emu.parity_every = emu.s_ok_fail_every = 0
    emu.loop_unlocked = True
    assert part.read_rate()[1] == FLAG_LOOP
