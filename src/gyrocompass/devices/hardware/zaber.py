"""A Zaber rotary stage over the Zaber ASCII protocol (pyserial), the second stage kind.

It shows the stage interface is not shaped around the VXM: a different protocol (lines
``/<device> <axis> <command>`` answered by ``@<device> <axis> OK|RJ IDLE|BUSY <flag> <value>``,
``../shared/hardware/FACTS.md``), a different resolution (microsteps: the rig file gives
``steps_per_deg``, or the driver reads ``limit.cycle.dist``, the microsteps of one turn), and a
controller that answers every command, so a refusal (``RJ``) is an error line of its own.  Zaber's
own ``zaber-motion`` library talks to the devices through a native binary; the ASCII protocol over
pyserial serves the same stages and runs against the emulator in the tests.

``direction`` maps the stage's positive count to the project's clockwise angle, as for the VXM.
"""

from __future__ import annotations

from typing import Any

from gyrocompass.devices.hardware.serial_link import SerialLink, wait_for_rest
from gyrocompass.devices.hardware.vxm import direction_sign
from gyrocompass.devices.interfaces import DeviceError


class ZaberStage:
    """A :class:`~gyrocompass.devices.interfaces.Stage` on a Zaber rotary stage (ASCII protocol).

    Parameters
    ----------
    port : str
        Serial device or pyserial URL.
    baud : int
        115200 (the ASCII protocol's default).
    device, axis : int
        The device's number in the chain and the axis (1).
    steps_per_deg : float or None
        Microsteps per degree; None reads ``limit.cycle.dist`` (microsteps per turn) / 360.
    direction : {"cw", "ccw"}
        Which way a positive count turns the stage, seen from above.
    timeout_s : float
        The longest wait for any answer, s.
    """

    def __init__(self, port: str, *, baud: int = 115200, device: int = 1, axis: int = 1,
                 steps_per_deg: float | None = None, direction: str = "cw", timeout_s: float = 2.0) -> None:
        self._sign = direction_sign(direction)
        self.port, self.baud, self.device, self.axis, self.direction = port, int(baud), int(device), int(axis), direction
        self._link = SerialLink(port, baud, what="Zaber stage", timeout_s=timeout_s)
        try:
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
            if words[2] == "RJ":
                raise DeviceError(f"Zaber stage on {self.port}: refused {command!r} ({words[5]})")
            return words[3], words[5]

    def move_to(self, angle_deg: float) -> None:
        """Start a move to an absolute angle (clockwise, deg)."""
        self._target = int(round(self._sign * angle_deg * self.steps_per_deg))
        self._ask(f"move abs {self._target}")

    def is_moving(self) -> bool:
        """Ask the status (the empty command)."""
        return self._ask("")[0] == "BUSY"

    def wait_until_stopped(self, timeout_s: float) -> None:
        """Poll until idle, then check the position against the target."""
        wait_for_rest(self.is_moving, stop=self.stop, kill=self.stop, timeout_s=timeout_s,
                      what=f"Zaber stage on {self.port}", count=self.count, target=self._target)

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
        self._ask("home")
        self.wait_until_stopped(timeout_s)

    def stop(self) -> None:
        """Decelerate to a stop; never raises."""
        try:
            self._link.write(f"/{self.device} {self.axis} stop\n".encode())
        except DeviceError:
            pass

    def describe(self) -> dict[str, Any]:
        """Driver, port, device id and scale."""
        return {"kind": "zaber", "port": self.port, "baud": self.baud, "device": self.device, "axis": self.axis,
                "device_id": self.device_id, "steps_per_deg": self.steps_per_deg, "direction": self.direction}

    def close(self) -> None:
        """Release the port; idempotent."""
        self._link.close()
