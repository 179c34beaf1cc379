"""The Velmex VXM stepper controller with a rotary table (the paper's B5990TS, section 3).

The driver keeps the controller on-line without echo (``F``) and runs every motion as a small
program: ``C`` (clear), ``S1M`` speed, ``A1M`` acceleration, ``IA1M<n>`` absolute index, ``R``
(the VXM command set; ``../shared/hardware/FACTS.md`` names the manuals).  It asks ``V`` for the
status and ``X`` for the motor count; every answer has a deadline, every move is verified by
reading the count back, and a controller that stops answering, answers nonsense or disappears
gives one line within that deadline, after the stage has been told to stop where that is possible.

Angles: the table turns ``1 / steps_per_deg`` deg per motor step (0.01 deg on the B5990TS, 90:1
worm and 400 steps per motor turn).  ``direction`` says which way a positive count turns the table
seen from above: ``"ccw"`` (the worm-gear tables' positive index, the default) or ``"cw"``.  This
is the one place where the controller's count becomes the project's clockwise stage angle
(:mod:`gyrocompass.core.conventions`): ``angle_deg = count / steps_per_deg`` for ``"cw"`` and
``-count / steps_per_deg`` for ``"ccw"``.
"""

from __future__ import annotations

import math
import re
from typing import Any

from gyrocompass.devices.hardware.serial_link import Link, on_port, wait_for_rest
from gyrocompass.devices.interfaces import DeviceError

_POSITION = re.compile(rb"^[A-Za-z]?\s*([+-]?\d{1,9})\s*$")
#: the VXM's speed range, steps/s, and acceleration range (units of 4000 steps/s^2)
SPEED_RANGE = (1, 6000)
ACCEL_RANGE = (1, 127)
#: one acceleration unit, steps/s^2 (FACTS.md: ``A1M<n>``, one unit = 4000 steps/s^2)
ACCEL_UNIT_STEPS_S2 = 4000.0
#: the largest absolute index the driver sends, steps (the controller's registers hold 24 bits)
MAX_STEPS = 16_000_000
HOME_MODES = ("negative-limit", "positive-limit", "none")


def direction_sign(direction: str) -> int:
    """+1 when a positive count turns the table clockwise seen from above, -1 counter-clockwise."""
    if direction not in ("cw", "ccw"):
        raise ValueError(f"direction={direction!r} must be 'cw' or 'ccw' (which way a positive count turns the table)")
    return 1 if direction == "cw" else -1


class VXMStage:
    """A :class:`~gyrocompass.devices.interfaces.Stage` on a Velmex VXM controller.

    Parameters
    ----------
    link : Link
        The connection to the controller (:meth:`open` opens a serial port at 9600 baud, the
        controller's default, and makes it).
    steps_per_deg : float
        Motor steps per degree of the table (100 on the B5990TS).
    direction : {"ccw", "cw"}
        Which way a positive count turns the table, seen from above.
    speed_steps_s, accel : int
        The motion's speed (steps/s, 1-6000) and acceleration (1-127 units of 4000 steps/s^2).
    home : {"negative-limit", "positive-limit", "none"}
        How :meth:`home` finds the reference: by running to the home/limit switch in that
        direction, or not at all (a table without a switch).
    home_backoff_deg : float
        How far :meth:`home` backs off the switch, deg: more than the switch's pressed span and
        hysteresis together.
    home_slow_steps_s : int
        The speed of the final approach to the switch, steps/s.
    """

    @classmethod
    def open(cls, port: str, *, baud: int = 9600, timeout_s: float = 2.0, **options: Any) -> VXMStage:
        """The stage on a serial port (device path, ``COM3`` or pyserial URL), every answer
        awaited at most ``timeout_s``; ``options`` as the class takes them."""
        return on_port(lambda link: cls(link, **options), port, baud, what="VXM", timeout_s=timeout_s)

    def __init__(self, link: Link, *, steps_per_deg: float = 100.0, direction: str = "ccw",
                 speed_steps_s: int = 2000, accel: int = 2, home: str = "negative-limit",
                 home_backoff_deg: float = 2.0, home_slow_steps_s: int = 100) -> None:
        self._sign = direction_sign(direction)
        if not SPEED_RANGE[0] <= speed_steps_s <= SPEED_RANGE[1]:
            raise ValueError(f"speed_steps_s={speed_steps_s} must be within {SPEED_RANGE[0]}..{SPEED_RANGE[1]}")
        if not ACCEL_RANGE[0] <= accel <= ACCEL_RANGE[1]:
            raise ValueError(f"accel={accel} must be within {ACCEL_RANGE[0]}..{ACCEL_RANGE[1]}")
        if not steps_per_deg > 0:
            raise ValueError(f"steps_per_deg={steps_per_deg} must be > 0")
        if home not in HOME_MODES:
            raise ValueError(f"home={home!r} must be one of {', '.join(HOME_MODES)}")
        if not 0 < home_backoff_deg <= 30:
            raise ValueError(f"home_backoff_deg={home_backoff_deg} must be within (0, 30] deg")
        if not SPEED_RANGE[0] <= home_slow_steps_s <= SPEED_RANGE[1]:
            raise ValueError(f"home_slow_steps_s={home_slow_steps_s} must be within {SPEED_RANGE[0]}..{SPEED_RANGE[1]}")
        self.home_backoff_deg, self.home_slow_steps_s = float(home_backoff_deg), int(home_slow_steps_s)
        self.port, self.baud, self.steps_per_deg, self.direction = link.port, link.baud, float(steps_per_deg), direction
        self.speed_steps_s, self.accel, self.home_mode = int(speed_steps_s), int(accel), home
        self._link = link
        self._target_steps: int | None = None
        self._moving = False
        try:
            self._link.write(b"F")  # on-line, no echo
            self._link.pause(0.05)
            self._link.discard_input()
            self.status_char = self._status()
        except DeviceError:
            self._link.close()
            raise

    # -- the wire
    def _status(self) -> str:
        """Ask ``V``: ``R`` ready, ``B`` busy, ``J`` jog; a ``^`` on the way ends the program."""
        self._link.write(b"V")
        reply = self._link.read_until(b"RBJ", asked="V")
        noise = reply[:-1].replace(b"^", b"").strip()
        if noise:
            raise DeviceError(f"VXM on {self.port}: answered {reply!r} to V, not R/B/J (baud {self.baud}? "
                              "another device on the port?)")
        return reply[-1:].decode()

    def count(self) -> int:
        """The motor count the controller reports (``X``), steps."""
        self._link.discard_input()
        self._link.write(b"X")
        reply = self._link.read_until(b"\r", asked="X").replace(b"^", b"")
        m = _POSITION.match(reply.strip())
        if not m:
            raise DeviceError(f"VXM on {self.port}: answered {reply!r} to X, not a signed step count "
                              f"(baud {self.baud}?)")
        return int(m.group(1))

    def _run(self, program: bytes) -> None:
        self._link.discard_input()
        self._link.write(b"C," + program + b",R")
        self._moving = True

    # -- the Stage interface
    def _steps(self, angle_deg: float) -> int:
        x = self._sign * angle_deg * self.steps_per_deg
        if not math.isfinite(x):  # (1e308 deg: no whole number of steps at all)
            raise DeviceError(f"VXM: {angle_deg:g} deg is beyond the controller's +-{MAX_STEPS} steps")
        steps = round(x)
        if abs(steps) > MAX_STEPS:
            raise DeviceError(f"VXM: {angle_deg:g} deg is {steps} steps, beyond the controller's +-{MAX_STEPS}")
        return int(steps)

    def move_to(self, angle_deg: float) -> None:
        """Start a move to an absolute angle (clockwise from the zero, deg)."""
        self._move(angle_deg, self.speed_steps_s)

    def move_at(self, angle_deg: float, speed_deg_s: float) -> None:
        """Start a move to an absolute angle cruising at ``speed_deg_s`` (the ``S1M`` speed, whole
        steps/s within the controller's range)."""
        steps_s = round(float(speed_deg_s) * self.steps_per_deg) if math.isfinite(speed_deg_s) else 0
        if not SPEED_RANGE[0] <= steps_s <= SPEED_RANGE[1]:
            raise DeviceError(f"VXM on {self.port}: {speed_deg_s:g} deg/s is {steps_s} steps/s, outside the "
                              f"controller's {SPEED_RANGE[0]}..{SPEED_RANGE[1]}")
        self._move(angle_deg, int(steps_s))

    def motion_limits(self) -> tuple[float, float]:
        """The configured speed and the acceleration (deg/s, deg/s^2)."""
        return self.speed_steps_s / self.steps_per_deg, self.accel * ACCEL_UNIT_STEPS_S2 / self.steps_per_deg

    def _move(self, angle_deg: float, speed_steps_s: int) -> None:
        if self._moving and self.is_moving():
            raise DeviceError(f"VXM on {self.port}: a move is still under way")
        target = self._steps(angle_deg)
        self._target_steps = target
        self._run(b"S1M%d,A1M%d,IA1M%d" % (speed_steps_s, self.accel, target))

    def is_moving(self) -> bool:
        """Ask the controller (``V``)."""
        moving = self._status() != "R"
        if not moving:
            self._moving = False
        return moving

    def wait_until_stopped(self, timeout_s: float) -> None:
        """Poll ``V`` until ready; then check the count against the target of the last move.

        Raises
        ------
        DeviceError
            Still moving after ``timeout_s`` (the stage is stopped), no answer, or the count read
            back is not the commanded one (a stall, a kill, a controller reset).
        """
        wait_for_rest(self.is_moving, stop=self.stop, kill=self.kill, timeout_s=timeout_s, what=f"VXM on {self.port}",
                      count=self.count, target=self._target_steps, link=self._link)

    def angle_deg(self) -> float:
        """The table's angle from the count (``X``), deg, clockwise."""
        return self._sign * self.count() / self.steps_per_deg

    def home(self, timeout_s: float) -> None:
        """Find the home switch's edge the same way every time and make it the zero (``N``).

        A real switch is pressed over a span, lets go only past its hysteresis, and is seen a
        little late, so one run at full speed stops a few steps into it, differently each time,
        and a table already on it does not move.  So, as one program: back off ``home_backoff_deg``
        away from the switch (off it, wherever the table was), run to it at full speed, back off
        again past its hysteresis, run to it at ``home_slow_steps_s`` and zero there; the slow
        approach meets the same edge from the same side within a fraction of a step.
        """
        if self.home_mode == "none":
            raise DeviceError(f"VXM on {self.port}: this table has no home switch (home = 'none' in the rig file); "
                              "set it by hand to its mark and zero it with 'gyrocompass stage RIG zero'")
        toward = b"-" if self.home_mode == "negative-limit" else b""
        away = b"" if self.home_mode == "negative-limit" else b"-"
        back = max(1, round(self.home_backoff_deg * self.steps_per_deg))
        self._target_steps = None
        self._run(b"S1M%d,A1M%d,I1M%s%d,I1M%s0,I1M%s%d,S1M%d,I1M%s0" % (
            self.speed_steps_s, self.accel, away, back, toward, away, back, self.home_slow_steps_s, toward))
        self.wait_until_stopped(timeout_s)
        self.zero()

    def zero(self) -> None:
        """Make the table's present angle the zero (``N``), checked by reading the count."""
        self._link.write(b"N")
        self._link.pause(0.05)
        self._target_steps = 0
        got = self.count()
        if got != 0:
            raise DeviceError(f"VXM on {self.port}: the count reads {got} after N, not 0")

    def _halt(self, command: bytes) -> None:
        try:
            self._link.write(command)
        except DeviceError:
            pass
        self._moving = False

    def stop(self) -> None:
        """Decelerate to a stop (``D``); never raises."""
        self._halt(b"D")

    def kill(self) -> None:
        """Stop now (``K``, no deceleration); never raises."""
        self._halt(b"K")

    def describe(self) -> dict[str, Any]:
        """Driver, port and settings."""
        return {"kind": "vxm", "port": self.port, "baud": self.baud, "steps_per_deg": self.steps_per_deg,
                "direction": self.direction, "speed_steps_s": self.speed_steps_s, "accel": self.accel,
                "home": self.home_mode, "home_backoff_deg": self.home_backoff_deg,
                "home_slow_steps_s": self.home_slow_steps_s, "status_at_connect": self.status_char}

    def close(self) -> None:
        """Stop a move under way and release the port; idempotent."""
        if self._link.is_open and self._moving:
            self.stop()
        self._link.close()
