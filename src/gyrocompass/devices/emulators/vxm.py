"""An emulated Velmex VXM controller driving one rotary table, on a pseudo-terminal.

It speaks the on-line command set the driver uses (``../shared/hardware/FACTS.md``, after the
VXM user manual): ``F``/``E``/``Q`` modes, ``C`` clear, program commands ``S1M<n>`` (speed,
steps/s), ``A1M<n>`` (acceleration), ``I1M<n>`` (relative index), ``IA1M<n>`` (absolute index),
``I1M0``/``I1M-0`` (run to the positive/negative limit or home switch), ``IA1M-0`` (set the
absolute zero here), joined by commas and started by ``R`` (``^`` when the program ends); the
immediate ``V`` (``R`` ready, ``B`` busy), ``X`` (signed position, 7 digits, CR), ``N`` (zero),
``D`` (decelerate to a stop), ``K`` (kill).

The shaft (:attr:`VXMEmulator.position`, steps from its power-on place) moves at the programmed
speed (a trapezoid with the programmed acceleration); the count ``X`` reports is the shaft less
the place where it was last zeroed.  ``time_scale`` runs the motion that many times faster than
real time for quick tests.

The home switch is a real one: it is pressed over a span of the shaft, ``switch_span_steps``
below ``home_switch_steps`` (repeated every turn of the table), and has hysteresis: once pressed
it lets go only ``switch_hysteresis_steps`` outside that span.  Run toward it (``I1M-0`` trips at
the span's upper edge, ``I1M0`` at its lower edge), the controller sees it a random latency of up
to ``switch_latency_s`` late and stops there, so a fast approach stops a few steps past the edge,
differently each time, and a slow one within a fraction of a step.  A run toward the switch while
it is pressed does not move.  Ordinary indexing passes through it (the table is rotary).
Faults: see :mod:`~gyrocompass.devices.emulators.pty_device`; ``silent_after_run`` goes silent the
moment the next program starts (a controller that dies mid-move).
"""

from __future__ import annotations

import bisect
import math
import random
import re
import time
from collections import deque

from gyrocompass.devices.emulators.pty_device import PtyDevice

_PROGRAM = re.compile(rb"(IA1M|I1M|S1M|A1M)(-?)(\d+)(?=[,\s\rRCVXNDKFEQ]|$)")
_IMMEDIATE = b"FEQCRVXNDK"
#: one acceleration unit of the VXM, steps/s^2 (FACTS.md)
ACCEL_UNIT_STEPS_S2 = 4000.0


class VXMEmulator(PtyDevice):
    """See the module notes.

    Parameters
    ----------
    steps_per_turn : int
        Motor steps per turn of the table (36000 on the B5990TS).
    home_switch_steps : int
        Where the home switch is, in the power-on count (modulo a turn).
    time_scale : float
        Motion runs this many times faster than real time (1 = real time).
    position_prefix : bytes
        What precedes the number in the answer to ``X`` (some firmware sends the axis letter).
    switch_span_steps, switch_hysteresis_steps : int
        How far the switch stays pressed, and how far past that it lets go (module notes).
    switch_latency_s : float
        The longest delay between the switch tripping and the motor stopping, s (of motion time).
    seed : int
        The latency's random stream.
    """

    def __init__(self, *, steps_per_turn: int = 36000, home_switch_steps: int = -12345, time_scale: float = 1.0,
                 position_prefix: bytes = b"", switch_span_steps: int = 50, switch_hysteresis_steps: int = 15,
                 switch_latency_s: float = 0.002, seed: int = 0) -> None:
        self.steps_per_turn = steps_per_turn
        self.home_switch_steps = home_switch_steps
        self.switch_span_steps, self.switch_hysteresis_steps = int(switch_span_steps), int(switch_hysteresis_steps)
        self.switch_latency_s = float(switch_latency_s)
        self._rng = random.Random(seed)
        self.time_scale = float(time_scale)
        self.position_prefix = position_prefix
        self.position = 0.0  # the shaft, steps from where it was at power-on (float while moving)
        self.zero = 0.0  # the shaft position where the controller's count is 0
        self.online = False
        self.echo = False
        self.speed = 2000.0
        self.accel_units = 2.0
        self.program: list[tuple[bytes, int, bool]] = []
        self.running: list[tuple[bytes, int, bool]] = []
        self.silent_after_run = False
        self.kills = 0
        self.programs_run = 0
        self._motion: dict | None = None
        self._last_t: float | None = None
        # where the shaft was while it moved lately, (host time, position): what a sensor on the
        # table saw at a past instant (:meth:`position_at`); still since ``_still_since``
        self._track: deque[tuple[float, float]] = deque(maxlen=8192)
        self._still_since = -math.inf
        self._buf = b""
        self.switch_pressed = self._in_span(self.position)
        super().__init__()

    @property
    def steps(self) -> int:
        """The motor count, as ``X`` reports it."""
        return int(round(self.position - self.zero))

    # -- input
    def on_bytes(self, data: bytes) -> None:
        """Parse and answer what the driver sent."""
        if self.echo:
            self.send(data)
        self._buf += data
        while self._buf:
            c = self._buf[:1]
            if c in b", \r\n\t":
                self._buf = self._buf[1:]
                continue
            m = _PROGRAM.match(self._buf)
            if m:
                self.program.append((m.group(1), int(m.group(3)), m.group(2) == b"-"))
                self._buf = self._buf[m.end():]
                continue
            if re.match(rb"(IA1M|I1M|S1M|A1M)-?\d*$", self._buf) or self._buf in (b"I", b"IA", b"IA1", b"I1", b"S", b"S1", b"A", b"A1"):
                return  # a program command still arriving
            self._buf = self._buf[1:]
            if c in _IMMEDIATE:
                self._immediate(c)
            # anything else is ignored, as the controller ignores what it does not know

    def _immediate(self, c: bytes) -> None:
        if c == b"F":
            self.online, self.echo = True, False
        elif c == b"E":
            self.online, self.echo = True, True
        elif c == b"Q":
            self.online = False
        elif c == b"C":
            self.program = []
        elif c == b"N":
            if self._motion is None:
                self.zero = self.position  # the count restarts here
        elif c == b"K":
            self.kills += 1
            self._motion, self.running = None, []
        elif c == b"D":
            if self._motion is not None:
                self._decelerate()
            self.running = []
        elif c == b"V":
            self.send(b"B" if (self._motion is not None or self.running) else b"R")
        elif c == b"X":
            n = self.steps
            self.send(self.position_prefix + (b"+" if n >= 0 else b"-") + b"%07d\r" % abs(n))
        elif c == b"R":
            if self._motion is None and not self.running and self.program:
                self.running = list(self.program)
                self.programs_run += 1
                if self.silent_after_run:
                    self.fault = "silent"

    # -- motion
    def _accel(self) -> float:
        return self.accel_units * ACCEL_UNIT_STEPS_S2

    def _start(self, target: float, *, stop_at_switch: int = 0) -> None:
        if stop_at_switch and self.switch_pressed:
            return  # already on the switch: a run toward it does not move
        self._motion = {"target": target, "v": 0.0, "switch": stop_at_switch}
        self._track.append((time.monotonic() if self._last_t is None else self._last_t, self.position))
        self._still_since = math.inf

    def position_at(self, t_s: float) -> float:
        """The shaft's position (steps) at host time ``t_s`` (``time.monotonic``), not later than
        now: an emulated sensor on the table that samples late, on a starved thread, still reads
        the table where it was at its sample's time."""
        with self._lock:
            if t_s >= self._still_since:
                return self.position
            k = bisect.bisect_right(self._track, t_s, key=lambda r: r[0])
            if k == 0:
                return self._track[0][1] if self._track else self.position
            if k == len(self._track):
                return self.position
            (t0, p0), (t1, p1) = self._track[k - 1], self._track[k]
            return p0 + (p1 - p0) * (t_s - t0) / (t1 - t0) if t1 > t0 else p1

    # -- the switch
    def _offset(self, position: float) -> float:
        """The shaft from the switch's upper edge, within half a turn either way, steps."""
        turn = self.steps_per_turn
        return (position - self.home_switch_steps + turn / 2) % turn - turn / 2

    def _in_span(self, position: float) -> bool:
        return -self.switch_span_steps <= self._offset(position) <= 0

    def _update_switch(self) -> None:
        r = self._offset(self.position)
        if self.switch_pressed:
            if r > self.switch_hysteresis_steps or r < -self.switch_span_steps - self.switch_hysteresis_steps:
                self.switch_pressed = False
        elif -self.switch_span_steps <= r <= 0:
            self.switch_pressed = True

    def _decelerate(self) -> None:
        assert self._motion is not None
        v = self._motion["v"]
        direction = math.copysign(1.0, self._motion["target"] - self.position)
        self._motion["target"] = self.position + direction * v * v / (2 * self._accel())
        self._motion["switch"] = 0

    def _next_command(self) -> None:
        while self.running and self._motion is None:
            name, value, negative = self.running.pop(0)
            signed = -value if negative else value
            if name == b"S1M":
                self.speed = float(max(1, min(6000, value)))
            elif name == b"A1M":
                self.accel_units = float(max(1, min(127, value)))
            elif name == b"IA1M":
                if negative and value == 0:
                    self.zero = self.position  # IA1M-0: the absolute zero is here
                else:
                    self._start(self.zero + signed)
            elif name == b"I1M":
                if value == 0:
                    self._start(self.position + (-1e12 if negative else 1e12), stop_at_switch=-1 if negative else 1)
                else:
                    self._start(self.position + signed)
            if not self.running and self._motion is None:
                self.send(b"^")

    def tick(self, now_s: float) -> None:
        """Advance the device to ``now_s``."""
        dt = 0.0 if self._last_t is None else (now_s - self._last_t) * self.time_scale
        self._last_t = now_s
        if self._motion is None:
            if self.running:
                self._next_command()
            return
        m = self._motion
        remaining = m["target"] - self.position
        direction = math.copysign(1.0, remaining)
        a = self._accel()
        # speed up to the programmed speed, slow down in time to stop on the target
        v_stop = math.sqrt(2 * a * abs(remaining))
        m["v"] = min(m["v"] + a * dt, self.speed, max(v_stop, 1.0))
        step = direction * m["v"] * dt
        before = self.position
        if abs(step) >= abs(remaining):
            self.position = m["target"]
        else:
            self.position += step
        if m["switch"]:
            # the edge a run toward the switch meets first: the upper one going down, the lower going up
            edge = self.home_switch_steps - (self.switch_span_steps if m["switch"] > 0 else 0)
            hit = self._crossed_switch(before, self.position, edge)
            if hit is not None:
                # seen a latency late: the motor stops that far past the edge, into the span
                late = m["v"] * self._rng.uniform(0.0, self.switch_latency_s)
                self.position = hit + direction * late
                m["target"] = self.position
        self._update_switch()
        if self.position == m["target"]:
            self.position = float(round(self.position))
            self._motion = None
            self._still_since = now_s
        self._track.append((now_s, self.position))
        if self._motion is None:
            if self.running:
                self._next_command()
            else:
                self.send(b"^")

    def _crossed_switch(self, a: float, b: float, h: float) -> float | None:
        """The first position ``h`` (modulo a turn) passed moving from shaft ``a`` to ``b`` (a excluded), if any."""
        turn = self.steps_per_turn
        if b > a:
            s = h + (math.floor((a - h) / turn) + 1) * turn
            return float(s) if s <= b else None
        s = h + (math.ceil((a - h) / turn) - 1) * turn
        return float(s) if s >= b else None
