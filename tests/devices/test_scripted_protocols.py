"""The serial drivers' protocols byte for byte, against scripts written from the manuals
(``../shared/hardware/FACTS.md``: the VXM command summary, Zaber's ASCII protocol), with no
thread, no pty and no sleep: a :class:`ScriptedLink` plays (sent, replied) pairs and fails on
any byte the script does not expect."""

from __future__ import annotations

import pytest

from gyrocompass.devices.emulators.scripted import ScriptedLink, ScriptError
from gyrocompass.devices.hardware.vxm import VXMStage
from gyrocompass.devices.hardware.zaber import ZaberStage
from gyrocompass.devices.interfaces import DeviceError

# VXM: on-line without echo (F, no reply), then the status (V: R ready)
VXM_CONNECT = [(b"F", b""), (b"V", b"R")]


def test_vxm_connects_moves_and_reads_back_by_the_manual():
    # B5990TS: 100 steps per deg; "cw": a positive count turns the table clockwise
    link = ScriptedLink(VXM_CONNECT + [
        (b"C,S1M2000,A1M2,IA1M9000,R", b""),  # clear, speed, acceleration, absolute index, run
        (b"V", b"B"), (b"V", b"B"), (b"V", b"^R"),  # busy, busy, the program's end mark and ready
        (b"X", b"+9000\r"),  # the count, checked against the target
        (b"X", b"X+9000\r"),  # the axis-letter prefix some firmware sends is stripped
    ], what="VXM")
    st = VXMStage(link, direction="cw")
    st.move_to(90.0)
    st.wait_until_stopped(10.0)
    assert st.angle_deg() == 90.0
    link.check_done()


def test_vxm_counter_clockwise_table_sends_the_negated_count():
    link = ScriptedLink(VXM_CONNECT + [(b"C,S1M2000,A1M2,IA1M-4500,R", b"")], what="VXM")
    st = VXMStage(link)  # the worm tables' default: a positive count turns counter-clockwise
    st.move_to(45.0)
    link.check_done()


def test_vxm_homing_program_and_zero():
    # back off 2 deg away from the negative switch (+200 steps), run to it (I1M-0), back off
    # again, approach slowly (100 steps/s) and zero (N), the count then 0
    link = ScriptedLink(VXM_CONNECT + [
        (b"C,S1M2000,A1M2,I1M200,I1M-0,I1M200,S1M100,I1M-0,R", b""),
        (b"V", b"R"), (b"N", b""), (b"X", b"0\r"),
    ], what="VXM")
    VXMStage(link).home(60.0)
    link.check_done()


def test_vxm_that_stays_busy_is_stopped_at_the_deadline_on_the_links_clock():
    # polls every 0.02 s of the link's time: 0, 0.02, 0.04, 0.06 > 0.05 -> decelerate (D)
    link = ScriptedLink(VXM_CONNECT + [(b"C,S1M2000,A1M2,IA1M100,R", b"")] + [(b"V", b"B")] * 4
                        + [(b"D", b"")], what="VXM")
    st = VXMStage(link, direction="cw")
    st.move_to(1.0)
    with pytest.raises(DeviceError, match=r"still moving after 0\.05 s; stopped it"):
        st.wait_until_stopped(0.05)
    link.check_done()


def test_vxm_silent_or_talking_nonsense_is_one_line():
    silent = ScriptedLink([(b"F", b""), (b"V", b"")], what="VXM", port="/dev/ttyUSB0", timeout_s=2.0)
    with pytest.raises(DeviceError) as info:
        VXMStage(silent)
    assert str(info.value) == ("VXM on /dev/ttyUSB0: no answer to V within 2 s; nothing came back "
                               "(powered? baud 9600? cable?)")
    assert silent.now_s() >= 2.0  # the deadline passed on the link's clock, nobody slept
    noisy = ScriptedLink([(b"F", b""), (b"V", b"hello R")], what="VXM")
    with pytest.raises(DeviceError, match="not R/B/J"):
        VXMStage(noisy)


def test_a_script_fails_on_a_byte_it_does_not_expect():
    link = ScriptedLink(VXM_CONNECT + [(b"C,S1M2000,A1M2,IA1M100,R", b"")], what="VXM")
    st = VXMStage(link)
    with pytest.raises(ScriptError, match="expects"):
        st.move_to(1.0)  # the script has the clockwise count; the default table sends -100


ZABER_CONNECT = [
    (b"/1 1 \n", b"@01 1 OK IDLE -- 0\r\n"),
    (b"/1 0 get deviceid\n", b"@01 0 OK IDLE -- 50081\r\n"),
    (b"/1 1 get limit.cycle.dist\n", b"@01 1 OK IDLE -- 360000\r\n"),  # microsteps per turn
]


def test_zaber_connects_moves_and_reads_back_by_the_ascii_protocol():
    link = ScriptedLink(ZABER_CONNECT + [
        (b"/1 1 move abs 45000\n", b"@01 1 OK BUSY -- 0\r\n"),
        (b"/1 1 \n", b"@01 1 OK BUSY -- 0\r\n"),
        (b"/1 1 \n", b"#01 1 an info line is skipped\r\n@01 1 OK IDLE -- 0\r\n"),
        (b"/1 1 get pos\n", b"@01 1 OK IDLE -- 45000\r\n"),
    ], what="Zaber stage", baud=115200)
    st = ZaberStage(link)
    assert st.steps_per_deg == 1000.0 and st.device_id == 50081
    st.move_to(45.0)
    st.wait_until_stopped(10.0)
    link.check_done()


def test_zaber_refusal_and_fault_flag_are_one_line_and_stop_the_stage():
    refused = ScriptedLink(ZABER_CONNECT + [(b"/1 1 move abs 45000\n", b"@01 1 RJ IDLE -- BADDATA\r\n")],
                           what="Zaber stage")
    with pytest.raises(DeviceError, match=r"refused 'move abs 45000' \(BADDATA\)"):
        ZaberStage(refused).move_to(45.0)
    # a stall (FS) while moving: the driver stops the stage before it says so
    stalled = ScriptedLink(ZABER_CONNECT + [
        (b"/1 1 move abs 1000\n", b"@01 1 OK BUSY -- 0\r\n"),
        (b"/1 1 \n", b"@01 1 OK IDLE FS 0\r\n"),
        (b"/1 1 stop\n", b""),
        (b"/1 1 stop\n", b""),  # and once more as the wait's own stop on a failed poll
    ], what="Zaber stage")
    st = ZaberStage(stalled)
    st.move_to(1.0)
    with pytest.raises(DeviceError, match=r"\(FS\)"):
        st.wait_until_stopped(10.0)
    stalled.check_done()


def test_vxm_refuses_a_move_while_one_is_under_way_after_asking():
    link = ScriptedLink(VXM_CONNECT + [(b"C,S1M2000,A1M2,IA1M100,R", b""), (b"V", b"B")], what="VXM")
    st = VXMStage(link, direction="cw")
    st.move_to(1.0)
    with pytest.raises(DeviceError, match="a move is still under way"):
        st.move_to(2.0)
    link.check_done()


def test_bridge_handshake_drains_what_a_killed_host_left_streaming():
    # a host killed mid-run never said H: the bridge's frames are still arriving after the new
    # host's H; they are drained, and the identity is the line that starts with the prefix
    from gyrocompass.devices.hardware.acquisition import HardwareClock
    from gyrocompass.devices.hardware.bridge import BridgeGyro

    frame = b"\xa5\x5a" + bytes(20)  # a frame's worth of stream, no line end in it
    ident = b"gyrocompass-bridge 2 scc1300-d02 rate_hz=1000 t_bits=32 startup=ok\n"
    link = ScriptedLink([(b"H", frame * 3), (b"I", frame[:7] + ident), (b"G", b""), (b"H", b"")], what="gyro bridge")
    g = BridgeGyro(link, HardwareClock())
    try:
        assert g.identity.startswith("gyrocompass-bridge 2") and "t_bits=32" in g.identity
    finally:
        g.close()
    assert link.sent == [b"H", b"I", b"G", b"H"]  # and halted again on close
