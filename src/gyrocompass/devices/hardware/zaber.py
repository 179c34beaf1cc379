"""A Zaber rotary stage over the Zaber ASCII protocol (pyserial), the second stage kind.

It shows the stage interface is not shaped around the VXM: a different protocol (lines
``/<device> <axis> <command>`` answered by ``@<device> <axis> OK|RJ IDLE|BUSY <flag> <value>``,
``../shared/hardware/FACTS.md``), a different resolution (microsteps: the rig file gives
``steps_per_deg``, or the driver reads ``limit.cycle.dist``, the microsteps of one turn), and a
controller that answers every command, so a refusal (``RJ``) is an error line of its own.  Zaber's
own ``zaber-motion`` library talks to the devices through a native binary; the ASCII protocol over
pyserial serves the same stages and runs against the emulator in the tests.

``direction`` maps the stage's positive count to the project's clockwise angle, as for the VXM.

Every reply carries a warning flag (its fifth word, ``--`` for none; Zaber's ASCII Protocol
Manual, "Warning Flags"): ``F...`` flags are faults (the stage stopped, or will not move as told),
``W...`` warnings, ``N...`` notes.  The driver reads the flag of every reply: a fault, an
unexpected limit, a displacement while standing still, or a lost reference once this session has
homed the stage ends what it was doing in one line, after telling the stage to stop; the supply
and temperature warnings are kept and shown by :meth:`ZaberStage.describe`; notes pass.  The flags
standing when the driver connects are reported there too and cleared (``warnings clear``): they
belong to whatever ran before.
"""

from __future__ import annotations

import math
from typing import Any

from gyrocompass.devices.hardware.serial_link import Link, on_port, wait_for_rest
from gyrocompass.devices.hardware.vxm import direction_sign
from gyrocompass.devices.interfaces import DeviceError


#: fault flags: the stage stopped or will not follow (every one ends the operation in one line)
FAULT_FLAGS = {"FF": "a critical system error", "FD": "its driver is disabled", "FQ": "an encoder error",
               "FS": "it stalled and stopped", "FT": "excessive twist", "FE": "a limit error",
               "FB": "a stream bounds error", "FP": "an interpolated path deviation"}
#: warnings that make the position untrustworthy (an error line too)
POSITION_WARNINGS = {"WL": "an unexpected limit trigger", "WM": "it was displaced while standing still"}
#: warnings that say the stage has no reference position (expected before homing, an error after)
REFERENCE_WARNINGS = {"WR": "no reference position", "WH": "it is not homed"}
#: warnings kept and reported, not fatal
SUPPLY_WARNINGS = {"WV": "the supply voltage is out of range", "WT": "the system temperature is high"}


class ZaberStage:
    """A :class:`~gyrocompass.devices.interfaces.Stage` on a Zaber rotary stage (ASCII protocol).

    Parameters
    ----------
    link : Link
        The connection to the stage (:meth:`open` opens a serial port at 115200 baud, the
        ASCII protocol's default, and makes it).
    device, axis : int
        The device's number in the chain and the axis (1).
    steps_per_deg : float or None
        Microsteps per degree; None reads ``limit.cycle.dist`` (microsteps per turn) / 360.
    direction : {"cw", "ccw"}
        Which way a positive count turns the stage, seen from above.
    """

    @classmethod
    def open(cls, port: str, *, baud: int = 115200, timeout_s: float = 2.0, **options: Any) -> ZaberStage:
        """The stage on a serial port (device path or pyserial URL), every answer awaited at most
        ``timeout_s``; ``options`` as the class takes them."""
        return on_port(lambda link: cls(link, **options), port, baud, what="Zaber stage", timeout_s=timeout_s)

    def __init__(self, link: Link, *, device: int = 1, axis: int = 1, steps_per_deg: float | None = None,
                 direction: str = "cw") -> None:
        self._sign = direction_sign(direction)
        self.port, self.baud, self.device, self.axis, self.direction = link.port, link.baud, int(device), int(axis), direction
        self._link = link
        port = link.port
        self._last_flag: str = "--"
        self._homed = False
        self._checking = False  # flags are read once the connection's own are cleared
        self.flags_at_connect: list[str] = []
        self.warnings: dict[str, str] = {}
        try:
            self._ask("")
            if self._last_flag != "--":
                self.flags_at_connect.append(self._last_flag)
                self._ask("warnings clear")
            self._checking = True
            self.device_id = int(self._ask("get deviceid", axis=0)[1])
            if steps_per_deg is None:
                steps_per_deg = int(self._ask("get limit.cycle.dist")[1]) / 360.0
        except DeviceError:
            self._link.close()
            raise
        except ValueError:
            self._link.close()
            raise DeviceError(f"Zaber stage on {port}: the device id or the cycle distance is not a number") from None
        if not steps_per_deg > 0:
            self._link.close()
            raise DeviceError(f"Zaber stage on {port}: steps_per_deg={steps_per_deg} must be > 0")
        self.steps_per_deg = float(steps_per_deg)
        self._target: int | None = None

    def _ask(self, command: str, *, axis: int | None = None) -> tuple[str, str]:
        """Send a command, return (IDLE|BUSY, value); DeviceError on a refusal or a malformed reply."""
        a = self.axis if axis is None else axis
        self._link.discard_input()
        self._link.write(f"/{self.device} {a} {command}\n".encode())
        while True:
            line = self._link.read_until(b"\n", asked=repr(command)).decode(errors="replace").strip()
            if line.startswith(("#", "!")) or not line:
                continue  # info and alert messages
            words = line.split()
            if len(words) < 6 or not words[0].startswith("@") or words[2] not in ("OK", "RJ"):
                raise DeviceError(f"Zaber stage on {self.port}: answered {line[:60]!r} to {command!r}, not a reply "
                                  f"(baud {self.baud}? ASCII protocol on?)")
            self._last_flag = words[4]
            if self._checking:
                self._check_flag(words[4], command)
            if words[2] == "RJ":
                raise DeviceError(f"Zaber stage on {self.port}: refused {command!r} ({words[5]})")
            return words[3], words[5]

    def _check_flag(self, flag: str, command: str) -> None:
        """Act on a reply's warning flag (see the module notes)."""
        if flag == "--" or flag.startswith("N"):
            return
        doing = f"after {command!r}" if command else "while moving"
        if flag in FAULT_FLAGS or flag in POSITION_WARNINGS or (flag in REFERENCE_WARNINGS and self._homed):
            meaning = FAULT_FLAGS.get(flag) or POSITION_WARNINGS.get(flag) or \
                f"{REFERENCE_WARNINGS[flag]}: it lost the reference it was homed to"
            self.stop()
            raise DeviceError(f"Zaber stage on {self.port}: the stage reports {meaning} ({flag}) {doing}; its "
                              "position cannot be trusted: check the load, the cable and the supply, then home it")
        if flag in SUPPLY_WARNINGS:
            self.warnings[flag] = SUPPLY_WARNINGS[flag]
        elif flag not in REFERENCE_WARNINGS:
            self.warnings[flag] = "a warning this driver does not know"

    def move_to(self, angle_deg: float) -> None:
        """Start a move to an absolute angle (clockwise, deg)."""
        x = self._sign * angle_deg * self.steps_per_deg
        if not math.isfinite(x):  # (1e308 deg: no whole number of microsteps at all)
            raise DeviceError(f"Zaber stage on {self.port}: {angle_deg:g} deg is beyond any position the stage can take")
        self._target = int(round(x))
        self._ask(f"move abs {self._target}")

    def is_moving(self) -> bool:
        """Ask the status (the empty command)."""
        return self._ask("")[0] == "BUSY"

    def wait_until_stopped(self, timeout_s: float) -> None:
        """Poll until idle, then check the position against the target."""
        wait_for_rest(self.is_moving, stop=self.stop, kill=self.stop, timeout_s=timeout_s,
                      what=f"Zaber stage on {self.port}", count=self.count, target=self._target, link=self._link)

    def count(self) -> int:
        """The position in microsteps."""
        value = self._ask("get pos")[1]
        try:
            return int(value)
        except ValueError:
            raise DeviceError(f"Zaber stage on {self.port}: the position {value!r} is not a number") from None

    def angle_deg(self) -> float:
        """The stage angle, deg, clockwise."""
        return self._sign * self.count() / self.steps_per_deg

    def home(self, timeout_s: float) -> None:
        """Home (the stage's own sensor) and wait; the position reads 0 after it."""
        self._target = 0
        self._homed = False  # the reference is being found: no flag about it counts yet
        self._ask("home")
        self.wait_until_stopped(timeout_s)
        self._homed = True

    def stop(self) -> None:
        """Decelerate to a stop; never raises."""
        try:
            self._link.write(f"/{self.device} {self.axis} stop\n".encode())
        except DeviceError:
            pass

    def describe(self) -> dict[str, Any]:
        """Driver, port, device id and scale."""
        return {"kind": "zaber", "port": self.port, "baud": self.baud, "device": self.device, "axis": self.axis,
                "device_id": self.device_id, "steps_per_deg": self.steps_per_deg, "direction": self.direction,
                "flags_at_connect": list(self.flags_at_connect), "warnings": dict(self.warnings)}

    def close(self) -> None:
        """Release the port; idempotent."""
        self._link.close()
