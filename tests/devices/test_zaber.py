"""The Zaber ASCII driver against its emulated stage (pty, real pyserial path)."""

from __future__ import annotations

import time

import pytest

from gyrocompass.devices.emulators.zaber import ZaberEmulator
from gyrocompass.devices.hardware.zaber import ZaberStage
from gyrocompass.devices.interfaces import DeviceError


@pytest.fixture
def emu():
    with ZaberEmulator(time_scale=20) as e:
        yield e


def test_scale_from_the_device_and_moves_read_back(emu):
    st = ZaberStage.open(emu.port)
    # 1 536 000 microsteps a turn, read from limit.cycle.dist
    assert st.steps_per_deg == pytest.approx(1_536_000 / 360)
    st.move_to(90.0)
    st.wait_until_stopped(30)
    assert emu.position == 384_000 and st.angle_deg() == pytest.approx(90.0)
    st.home(30)
    assert st.angle_deg() == 0.0 and emu.homed
    st.close()


def test_direction_flip(emu):
    st = ZaberStage.open(emu.port, direction="ccw", steps_per_deg=1000.0)
    st.move_to(10.0)
    st.wait_until_stopped(30)
    assert emu.position == -10_000 and st.angle_deg() == pytest.approx(10.0)
    st.close()


def test_refusal_is_an_error_line(emu):
    st = ZaberStage.open(emu.port)
    with pytest.raises(DeviceError, match=r"refused 'spin' \(BADCOMMAND\)"):
        st._ask("spin")
    # an angle whose microsteps overflow a float (it was an OverflowError): nothing sent
    for angle in (1e308, -1e308):
        with pytest.raises(DeviceError, match="beyond any position the stage can take"):
            st.move_to(angle)
    st.close()


def test_silent_after_move_and_garbage(emu):
    st = ZaberStage.open(emu.port, timeout_s=0.5)
    emu.time_scale = 1.0
    emu.silent_after_move = True
    st.move_to(180.0)
    t0 = time.monotonic()
    with pytest.raises(DeviceError, match="no answer"):
        st.wait_until_stopped(600)
    assert time.monotonic() - t0 < 2.0
    emu.fault = "garbage"
    with pytest.raises(DeviceError, match="not a reply|no answer"):
        st.angle_deg()
    st.close()


def test_a_stall_ends_the_move_in_one_line(emu):
    """The motor stalls a third of the way: the reply's FS flag, not a wrong read-back later."""
    st = ZaberStage.open(emu.port)
    st.home(30)
    emu.stall_at = 128_000.0
    st.move_to(90.0)
    with pytest.raises(DeviceError) as info:
        st.wait_until_stopped(30)
    msg = str(info.value)
    assert "stalled and stopped (FS)" in msg and "\n" not in msg and "home it" in msg
    t_end = time.monotonic() + 2.0
    while b"stop" not in bytes(emu.received) and time.monotonic() < t_end:
        time.sleep(0.01)
    assert b"stop" in bytes(emu.received)  # told to stop


def test_a_lost_reference_after_homing_is_an_error_and_before_homing_is_not(emu):
    st = ZaberStage.open(emu.port)
    assert st.flags_at_connect == ["WR"]  # never homed: said, not fatal
    st.move_to(1.0)
    st.wait_until_stopped(30)
    st.home(30)
    emu.lose_reference()
    with pytest.raises(DeviceError, match=r"no reference position: it lost the reference it was homed to \(WR\)"):
        st.angle_deg()


@pytest.mark.parametrize("flag,fatal", [("WL", True), ("WM", True), ("FD", True), ("WV", False), ("WT", False),
                                        ("NI", False)])
def test_standing_flags(emu, flag, fatal):
    st = ZaberStage.open(emu.port)
    st.home(30)
    emu.flag = flag
    if fatal:
        with pytest.raises(DeviceError, match=rf"\({flag}\)"):
            st.move_to(5.0)
    else:
        st.move_to(5.0)
        st.wait_until_stopped(30)
        assert st.angle_deg() == pytest.approx(5.0, abs=1e-3)
        assert (flag in st.describe()["warnings"]) is flag.startswith("W")


def test_flags_standing_at_connect_are_reported_and_cleared(emu):
    emu.homed = True
    emu.flag = "FS"  # left by whatever ran before
    st = ZaberStage.open(emu.port)
    assert st.flags_at_connect == ["FS"] and emu.flag is None
    st.close()
