"""An emulated Zaber rotary stage speaking the Zaber ASCII protocol, on a pseudo-terminal.

Commands are lines ``/<device> <axis> <command ...>`` ended by LF or CR; replies are
``@<device> <axis> <OK|RJ> <IDLE|BUSY> <flag> <value>`` ended by CR LF (Zaber's ASCII protocol
manual; ``../shared/hardware/FACTS.md``).  It knows ``move abs <n>``, ``move rel <n>``, ``home``,
``stop``, ``estop``, ``get pos``, ``get deviceid``, ``get limit.cycle.dist``, ``set maxspeed <n>``
``warnings clear`` and the empty command (status).  Unknown commands are rejected with
``RJ ... BADCOMMAND``, as the devices do.  The motion runs at ``maxspeed`` (microsteps/s) times
``time_scale``.

Warning flags: ``WR`` until homed; :attr:`ZaberEmulator.stall_at` makes the motor stall there
(it stops, and every reply carries ``FS`` until ``warnings clear`` or a home);
:attr:`ZaberEmulator.flag` sets any other standing flag (``WL``, ``WV``, ...) the same way, and
:meth:`ZaberEmulator.lose_reference` forgets the home (``WR`` again).
"""

from __future__ import annotations

from gyrocompass.devices.emulators.pty_device import PtyDevice


class ZaberEmulator(PtyDevice):
    """See the module notes; ``microsteps_per_turn`` sets the stage's resolution."""

    def __init__(self, *, device: int = 1, device_id: int = 50419, microsteps_per_turn: int = 1_536_000,
                 time_scale: float = 1.0) -> None:
        self.device, self.device_id, self.microsteps_per_turn = device, device_id, microsteps_per_turn
        self.time_scale = float(time_scale)
        self.position = 0.0
        self.target: float | None = None
        self.maxspeed = 153_600.0  # microsteps/s: 36 deg/s
        self.homed = False
        self.silent_after_move = False
        self.stall_at: float | None = None
        self.flag: str | None = None
        self._line = b""
        self._last_t: float | None = None
        super().__init__()

    @property
    def busy(self) -> bool:
        """Whether a motion is under way."""
        return self.target is not None

    def _reply(self, axis: int, ok: bool, value: str) -> None:
        state = "BUSY" if self.busy else "IDLE"
        flag = self.flag or ("--" if self.homed else "WR")  # WR: no reference position (not homed)
        self.send(f"@{self.device:02d} {axis} {'OK' if ok else 'RJ'} {state} {flag} {value}\r\n".encode())

    def on_bytes(self, data: bytes) -> None:
        """Parse and answer what the driver sent."""
        self._line += data
        while True:
            cut = min((i for i in (self._line.find(b"\n"), self._line.find(b"\r")) if i >= 0), default=-1)
            if cut < 0:
                return
            line, self._line = self._line[:cut], self._line[cut + 1:]
            if line.strip():
                self._command(line.decode(errors="replace").strip())

    def _command(self, line: str) -> None:
        if not line.startswith("/"):
            return
        words = line[1:].split()
        if words and words[0].isdigit():
            if int(words.pop(0)) not in (0, self.device):
                return
        axis = int(words.pop(0)) if words and words[0].isdigit() else 0
        cmd = " ".join(words)
        if cmd == "":
            self._reply(axis, True, "0")
        elif cmd.startswith("move abs ") or cmd.startswith("move rel "):
            try:
                n = int(words[2])
            except (IndexError, ValueError):
                self._reply(axis, False, "BADDATA")
                return
            self.target = float(n if words[1] == "abs" else self.position + n)
            self._reply(axis, True, "0")
            if self.silent_after_move:
                self.fault = "silent"
        elif cmd == "home":
            self.target = 0.0
            self.homed = True
            self.flag = None
            self._reply(axis, True, "0")
        elif cmd == "warnings clear":
            self._reply(axis, True, self.flag or "--")
            self.flag = None
        elif cmd in ("stop", "estop"):
            self.target = None
            self.position = float(round(self.position))
            self._reply(axis, True, "0")
        elif cmd == "get pos":
            self._reply(axis, True, str(int(round(self.position))))
        elif cmd == "get deviceid":
            self._reply(axis, True, str(self.device_id))
        elif cmd == "get limit.cycle.dist":
            self._reply(axis, True, str(self.microsteps_per_turn))
        elif cmd.startswith("set maxspeed "):
            self.maxspeed = float(words[2])
            self._reply(axis, True, "0")
        else:
            self._reply(axis, False, "BADCOMMAND")

    def tick(self, now_s: float) -> None:
        """Advance the device to ``now_s``."""
        dt = 0.0 if self._last_t is None else (now_s - self._last_t) * self.time_scale
        self._last_t = now_s
        if self.target is None:
            return
        step = self.maxspeed * dt
        before = self.position
        if abs(self.target - self.position) <= step:
            self.position, self.target = self.target, None
        else:
            self.position += step if self.target > self.position else -step
        if self.stall_at is not None and min(before, self.position) <= self.stall_at <= max(before, self.position) \
                and before != self.stall_at:
            self.position, self.target, self.flag = float(round(self.stall_at)), None, "FS"

    def lose_reference(self) -> None:
        """Forget the home (as after a power loss or a slip): replies carry ``WR`` again."""
        self.homed = False
