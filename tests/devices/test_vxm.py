"""The VXM driver against the emulated controller on a pseudo-terminal (the real pyserial path):
the wire bytes, the step/degree/direction mapping, the read-back check, and every fault with a
bounded time to its one-line error."""

from __future__ import annotations

import time

import numpy as np
import pytest

from gyrocompass.devices.emulators.vxm import VXMEmulator
from gyrocompass.devices.hardware.vxm import VXMStage
from gyrocompass.devices.interfaces import DeviceError


def heard(emu, predicate, timeout_s=1.0) -> bytes:
    """What the emulator received, once ``predicate`` holds of it (its thread reads asynchronously)."""
    t_end = time.monotonic() + timeout_s
    while not predicate(bytes(emu.received)) and time.monotonic() < t_end:
        time.sleep(0.005)
    return bytes(emu.received)


@pytest.fixture
def emu():
    with VXMEmulator(time_scale=50) as e:
        yield e


def test_connect_puts_the_controller_on_line_and_asks_its_status(emu):
    st = VXMStage.open(emu.port)
    assert emu.online and not emu.echo
    assert heard(emu, lambda b: len(b) >= 2).startswith(b"FV")
    assert st.describe()["status_at_connect"] == "R"
    st.close()


@pytest.mark.parametrize("direction,steps", [("ccw", -9000), ("cw", 9000)])
def test_move_maps_clockwise_degrees_to_steps_in_one_place(emu, direction, steps):
    st = VXMStage.open(emu.port, direction=direction)
    emu.received.clear()
    st.move_to(90.0)
    # one program: clear, speed, acceleration, absolute index, run
    expected = b"C,S1M2000,A1M2,IA1M%d,R" % steps
    assert heard(emu, lambda b: len(b) >= len(expected)) == expected
    st.wait_until_stopped(30)
    assert emu.steps == steps and st.angle_deg() == 90.0
    st.move_to(-12.34)
    st.wait_until_stopped(30)
    assert emu.steps == -steps * 1234 // 9000 and st.angle_deg() == pytest.approx(-12.34)
    st.close()


def test_a_move_at_a_speed_sends_that_speed_in_steps_and_refuses_one_beyond_the_controller(emu):
    # FACTS.md: S1M<n> is the speed in steps/s (1-6000), one unit of A1M<n> 4000 steps/s^2; the
    # B5990TS turns 100 steps a degree
    st = VXMStage.open(emu.port, direction="cw")
    assert st.motion_limits() == (20.0, 80.0)  # the driver's 2000 steps/s and A1M2
    emu.received.clear()
    st.move_at(45.0, 2.5)
    expected = b"C,S1M250,A1M2,IA1M4500,R"
    assert heard(emu, lambda b: len(b) >= len(expected)) == expected
    st.wait_until_stopped(60)
    assert st.angle_deg() == 45.0
    with pytest.raises(DeviceError, match="6000"):
        st.move_at(90.0, 61.0)  # 6100 steps/s
    # an angle whose steps overflow a float (it was an OverflowError), and one beyond the range
    emu.received.clear()
    for angle in (1e308, -1e308, 1e6):
        with pytest.raises(DeviceError, match=r"beyond the controller's \+-16000000"):
            st.move_to(angle)
    assert b"IA" not in bytes(emu.received)  # nothing sent
    st.close()


def test_position_reply_with_an_axis_letter_is_read():
    with VXMEmulator(time_scale=50, position_prefix=b"X") as e:
        st = VXMStage.open(e.port, direction="cw")
        st.move_to(1.5)
        st.wait_until_stopped(30)
        assert st.angle_deg() == 1.5
        st.close()


def test_home_runs_to_the_switch_and_zeroes_there(emu):
    st = VXMStage.open(emu.port, direction="cw")
    st.move_to(30.0)
    st.wait_until_stopped(30)
    st.home(60)
    assert emu.steps == 0 and st.angle_deg() == 0.0
    assert b"I1M-0" in bytes(emu.received)
    # the switch is where the count restarted: homing again does not move the zero
    st.move_to(100.0)
    st.wait_until_stopped(30)
    st.home(60)
    assert st.angle_deg() == 0.0
    st.close()


def _fast_single_approach(emu, st) -> float:
    """What homing was before: one run to the switch at full speed, zero there."""
    st._target_steps = None  # the run ends where the switch stops it: no count to check
    st._run(b"S1M2000,A1M2,I1M-0")
    st.wait_until_stopped(60)
    return emu.position


def test_ten_homings_from_random_angles_find_one_zero_on_a_hysteretic_switch():
    """The switch is pressed over 50 steps, lets go 15 steps past them and is seen up to 2 ms late:
    one run at full speed stops up to 4 steps into it, so the old homing's zero spreads; backing
    off, a fast run, backing off past the hysteresis and a slow run find one edge.  Some starts
    lie on the switch itself (a run toward it would not move)."""
    import random

    rng = random.Random(20)
    with VXMEmulator(time_scale=50, home_switch_steps=-12345, switch_span_steps=50, switch_hysteresis_steps=15,
                     switch_latency_s=0.002, seed=4) as e:
        st = VXMStage.open(e.port, direction="cw")
        edge = e.home_switch_steps
        turn = e.steps_per_turn
        # once homed, the switch is pressed from count -50 to 0: the last three starts lie on it
        starts = [rng.uniform(-180.0, 180.0) for _ in range(7)] + [-0.2, -0.4, -0.1]
        zeros, pressed = [], []
        for angle in starts:
            st.move_to(angle)
            st.wait_until_stopped(60)
            pressed.append(e.switch_pressed)
            st.home(120)
            assert st.angle_deg() == 0.0
            zeros.append((e.zero - edge + turn / 2) % turn - turn / 2)  # the zero from the edge, steps
        assert max(np.abs(zeros)) <= 1.0 and max(zeros) - min(zeros) <= 1.0, zeros
        assert pressed[-3:] == [True, True, True], pressed
        # a start on the switch: the old single approach does not move at all
        st.move_to(-0.2)
        st.wait_until_stopped(60)
        assert e.switch_pressed
        before = e.position
        assert _fast_single_approach(e, st) == before
        # and from off the switch it stops where the latency left it: a spread of several steps
        fast = []
        for angle in starts[:7]:
            st.move_to(angle)
            st.wait_until_stopped(60)
            st.move_to(angle + 5.0)  # off the switch for sure
            st.wait_until_stopped(60)
            fast.append(_fast_single_approach(e, st))
        fast = [(f - edge + turn / 2) % turn - turn / 2 for f in fast]
        assert max(fast) - min(fast) >= 2.0, fast
        st.close()


def test_a_table_without_home_switch_says_how_to_zero(emu):
    st = VXMStage.open(emu.port, home="none")
    with pytest.raises(DeviceError, match="no home switch"):
        st.home(10)
    st.close()


def _timed(fn):
    t0 = time.monotonic()
    with pytest.raises(DeviceError) as info:
        fn()
    return str(info.value), time.monotonic() - t0


def test_silent_controller_one_line_within_the_timeout(emu):
    st = VXMStage.open(emu.port, timeout_s=1.0)
    emu.fault = "silent"
    msg, took = _timed(st.angle_deg)
    assert "no answer to X within 1 s" in msg and "\n" not in msg and took < 2.0
    st.close()


def test_silent_mid_move_stops_the_stage_and_ends_in_one_line(emu):
    st = VXMStage.open(emu.port, timeout_s=1.0)
    emu.time_scale = 1.0  # a long move
    emu.silent_after_run = True
    st.move_to(180.0)
    msg, took = _timed(lambda: st.wait_until_stopped(600))
    assert "no answer to V" in msg and took < 3.0
    # the driver told it to decelerate (the emulator heard it, though it no longer answers)
    assert heard(emu, lambda b: b.endswith(b"D")).endswith(b"D")
    st.close()


def test_garbage_and_late_answers(emu):
    st = VXMStage.open(emu.port, timeout_s=0.5)
    emu.fault = "garbage"
    msg, _ = _timed(st.angle_deg)
    assert "VXM on" in msg and ("not a signed step count" in msg or "no answer" in msg)
    emu.fault = "late"
    emu.late_s = 2.0
    msg, took = _timed(st.angle_deg)
    assert "no answer to X within 0.5 s" in msg and took < 1.5
    st.close()


def test_wrong_device_on_the_port_is_named(emu):
    emu.fault = "garbage"
    with pytest.raises(DeviceError, match="not R/B/J|no answer to V"):
        VXMStage.open(emu.port, timeout_s=0.5)


def test_unplugged_adapter(emu):
    st = VXMStage.open(emu.port)
    emu.vanish()
    msg, took = _timed(st.angle_deg)
    assert "vanished" in msg and took < 1.0
    st.close()  # still safe


def test_read_back_that_disagrees_is_an_error(emu):
    st = VXMStage.open(emu.port, direction="cw")
    emu.time_scale = 1.0
    st.move_to(90.0)
    time.sleep(0.2)
    emu._immediate(b"K")  # someone kills it at the front panel
    with pytest.raises(DeviceError, match="stopped at .* not the commanded 9000"):
        st.wait_until_stopped(30)
    st.close()


def test_moving_timeout_stops_the_stage(emu):
    st = VXMStage.open(emu.port)
    emu.time_scale = 1.0
    st.move_to(300.0)
    msg, took = _timed(lambda: st.wait_until_stopped(0.5))
    assert "still moving after 0.5 s; stopped it" in msg and took < 2.0
    assert b"D" in heard(emu, lambda b: b"D" in b[-3:])[-3:]
    st.close()


def test_no_such_port_and_bad_settings(tmp_path):
    with pytest.raises(DeviceError, match="cannot open the port"):
        VXMStage.open("/dev/does-not-exist")
    # a device or a file that is no terminal: said so (it was "Inappropriate ioctl for device")
    (tmp_path / "port").write_text("")
    for port in ("/dev/null", str(tmp_path / "port")):
        with pytest.raises(DeviceError, match="cannot open the port .not a serial port"):
            VXMStage.open(port)
    # refused before a byte is sent
    from gyrocompass.devices.emulators.scripted import ScriptedLink

    with pytest.raises(ValueError, match="direction"):
        VXMStage(ScriptedLink([]), direction="up")
    with pytest.raises(ValueError, match="speed_steps_s"):
        VXMStage(ScriptedLink([]), speed_steps_s=10_000)


@pytest.mark.parametrize("where", ["write", "flush", "read", "in_waiting"])
@pytest.mark.parametrize("exc", ["termios", "oserror", "serial", "typeerror"])
def test_every_error_a_vanishing_port_raises_is_one_line(where, exc):
    """pyserial's flush() raises termios.error (not an OSError) when the adapter is pulled; its
    reads raise SerialException, the OS EIO, and a closed descriptor a TypeError: each one line."""
    import termios

    import serial

    from gyrocompass.devices.hardware.serial_link import SerialLink

    errors = {"termios": termios.error(5, "Input/output error"), "oserror": OSError(5, "Input/output error"),
              "serial": serial.SerialException("device reports readiness to read but returned no data"),
              "typeerror": TypeError("an integer is required (got type NoneType)")}

    class Gone:
        def __getattr__(self, name):
            raise AssertionError(name)

        def _raise(self, *a):
            raise errors[exc]

        def write(self, data):
            return self._raise() if where == "write" else len(data)

        def flush(self):
            return self._raise() if where == "flush" else None

        def read(self, n=1):
            return self._raise() if where == "read" else b""

        @property
        def in_waiting(self):
            return self._raise() if where == "in_waiting" else 1

        def close(self):
            raise errors[exc]

    link = SerialLink("loop://", 9600, what="VXM", timeout_s=0.2)
    link._ser.close()
    link._ser = Gone()
    with pytest.raises(DeviceError) as info:
        link.write(b"X")
        link.read_until(b"\r", asked="X")
        link.discard_input()
    msg = str(info.value)
    assert msg.startswith("VXM on loop://: ") and "\n" not in msg, msg
    if where in ("write", "flush", "read", "in_waiting") and "no answer" not in msg:
        assert "the port vanished" in msg, msg
    link.close()  # never raises, whatever close() does


@pytest.mark.parametrize("exc", ["termios", "oserror"])
def test_a_signal_during_the_drain_is_waited_out_not_called_a_vanished_port(exc):
    """A signal with a Python handler (Ctrl-C, a stop signal, a profiler attaching) breaks off
    ``tcdrain`` with EINTR, and termios, unlike Python's own OS calls (PEP 475), does not retry it:
    at 9600 baud a VXM command spends tens of ms there.  The write is taken up again and the
    bytes arrive; only an interruption that goes on past the write's 2 s is an error (one line)."""
    import errno
    import termios

    from gyrocompass.devices.hardware.serial_link import SerialLink

    interrupted = {"termios": termios.error(errno.EINTR, "Interrupted system call"),
                   "oserror": InterruptedError(errno.EINTR, "Interrupted system call")}[exc]
    link = SerialLink("loop://", 9600, what="VXM", timeout_s=0.5)
    drains = []
    real_flush = link._ser.flush

    def flush():
        drains.append(1)
        if len(drains) <= 2:
            raise interrupted
        return real_flush()

    link._ser.flush = flush
    link.write(b"V\r")
    assert len(drains) == 3 and link.read_until(b"\r", asked="V") == b"V\r"  # loop:// sends it back

    def always():
        raise interrupted

    link._ser.flush = always
    t0 = time.monotonic()
    with pytest.raises(DeviceError) as info:
        link.write(b"V\r")
    assert 1.9 < time.monotonic() - t0 < 10.0
    msg = str(info.value)
    assert "did not finish" in msg and "vanished" not in msg and "\n" not in msg, msg
    link.close()
