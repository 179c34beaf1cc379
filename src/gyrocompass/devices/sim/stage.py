"""A simulated rotary stage like the Velmex B5990TS on its VXM controller.

Commands are quantised to the motor step (0.01 deg); each move lands with a random positioning
error and, on a reversal, the backlash; the motion is a trapezoid of speed and acceleration
followed by a damped settling oscillation.  The controller reports the commanded motor position
(an open-loop stepper has no encoder), so the read-back differs from the true angle by exactly
those errors, which only the simulation knows.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from gyrocompass.core.support.jsonable import generator_state, set_generator_state
from gyrocompass.core.support.validation import Limit, check_fields
from gyrocompass.devices.interfaces import DeviceError
from gyrocompass.devices.sim.world import SimWorld, _Move, settled_after_s


_STAGE_LIMITS = {
    "step_deg": Limit(0.0, 10.0, "deg", lo_open=True),
    "speed_deg_s": Limit(0.0, 1e3, "deg/s", lo_open=True),
    "accel_deg_s2": Limit(0.0, 1e4, "deg/s^2", lo_open=True),
    "stage_position_sd_deg": Limit(0.0, 10.0, "deg"),
    "backlash_deg": Limit(0.0, 10.0, "deg"),
    "settle_amplitude_deg": Limit(0.0, 10.0, "deg"),
    "settle_time_constant_s": Limit(0.0, 60.0, "s", lo_open=True),
    "settle_frequency_hz": Limit(0.0, 1e3, "Hz", lo_open=True),
    "max_angle_deg": Limit(0.0, 1e9, "deg", lo_open=True),
}


@dataclass(frozen=True)
class StageSpec:
    """Stage parameters, units in the names."""

    step_deg: float = 0.01
    speed_deg_s: float = 20.0
    accel_deg_s2: float = 40.0
    stage_position_sd_deg: float = 0.005
    backlash_deg: float = 0.0
    settle_amplitude_deg: float = 0.01
    settle_time_constant_s: float = 0.2
    settle_frequency_hz: float = 5.0
    max_angle_deg: float = 1e6

    def __post_init__(self) -> None:
        check_fields(self, _STAGE_LIMITS, "stage")

    def as_dict(self) -> dict:
        """The fields as a plain dict."""
        return asdict(self)

    @property
    def done_after_motion_s(self) -> float:
        """How long after its motion the stage says a move is done: it waits out its ring-down
        (:func:`~gyrocompass.devices.sim.world.settled_after_s`)."""
        return settled_after_s(self.settle_amplitude_deg, self.settle_time_constant_s)


class SimStage:
    """The :class:`~gyrocompass.devices.interfaces.Stage` of a simulated rig."""

    def __init__(self, spec: StageSpec, world: SimWorld, seed) -> None:
        self.spec = spec
        self.world = world
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self._rng = np.random.default_rng(ss)
        self._motor_deg = 0.0  # commanded position, what the controller reports
        self._actual_deg = 0.0  # where the shaft will come to rest
        self._last_dir = 0.0
        self.moves = 0

    def state_dict(self) -> dict:
        """The random generator, the commanded and actual angles and the last direction."""
        return {"rng": generator_state(self._rng), "motor_deg": self._motor_deg, "actual_deg": self._actual_deg,
                "last_dir": self._last_dir, "moves": self.moves}

    def load_state_dict(self, state: dict) -> None:
        """Continue from :meth:`state_dict`; ValueError when malformed."""
        try:
            set_generator_state(self._rng, state["rng"])
            motor, actual, last = float(state["motor_deg"]), float(state["actual_deg"]), float(state["last_dir"])
            moves = state["moves"]
        except (KeyError, TypeError) as exc:
            raise ValueError(f"simulated stage: malformed state ({exc})") from None
        if isinstance(moves, bool) or not isinstance(moves, int) or moves < 0:
            raise ValueError(f"simulated stage: moves={moves!r} must be a whole number >= 0")
        self._motor_deg, self._actual_deg, self._last_dir, self.moves = motor, actual, last, moves

    def close(self) -> None:
        """Nothing to release."""

    def _quantise(self, angle_deg: float) -> float:
        return round(angle_deg / self.spec.step_deg) * self.spec.step_deg

    def move_to(self, angle_deg: float) -> None:
        """Start a move to ``angle_deg`` (quantised to the step); see the interface."""
        self.move_at(angle_deg, self.spec.speed_deg_s)

    def motion_limits(self) -> tuple[float, float]:
        """Top speed and acceleration, deg/s and deg/s^2 (:class:`~gyrocompass.devices.interfaces.TurnsAtSpeed`)."""
        return self.spec.speed_deg_s, self.spec.accel_deg_s2

    def move_at(self, angle_deg: float, speed_deg_s: float) -> None:
        """Start a move to ``angle_deg`` cruising at ``speed_deg_s`` (at most the spec's speed)."""
        if not (math.isfinite(speed_deg_s) and 0 < speed_deg_s <= self.spec.speed_deg_s * (1 + 1e-12)):
            raise DeviceError(f"stage: speed_deg_s={speed_deg_s} must lie in (0, {self.spec.speed_deg_s:g}] deg/s")
        if not math.isfinite(angle_deg) or abs(angle_deg) > self.spec.max_angle_deg:
            raise DeviceError(f"stage: angle_deg={angle_deg} is outside [-{self.spec.max_angle_deg:g}, {self.spec.max_angle_deg:g}]")
        now = self.world.clock.now_s()
        if self.is_moving():
            raise DeviceError("stage: a move was commanded while the previous one is still running")
        target = self._quantise(angle_deg)
        delta = target - self._motor_deg
        if delta == 0:
            return
        direction = math.copysign(1.0, delta)
        start = self.world.actual_angle_deg(now)
        error = self.spec.stage_position_sd_deg * float(self._rng.standard_normal())
        backlash = 0.0
        if self._last_dir != 0.0 and direction != self._last_dir:
            backlash = -direction * self.spec.backlash_deg
        self._actual_deg = self._actual_deg + delta + error + backlash
        self._motor_deg = target
        self._last_dir = direction
        self.world.add_move(
            _Move(now, start, self._actual_deg, self.spec.accel_deg_s2, float(speed_deg_s),
                  self.spec.settle_amplitude_deg, self.spec.settle_time_constant_s, self.spec.settle_frequency_hz)
        )
        self.moves += 1

    def is_moving(self) -> bool:
        """Whether the shaft is still moving or settling."""
        return self.world.clock.now_s() < self.world.motion_end_s()

    def wait_until_stopped(self, timeout_s: float) -> None:
        """Advance the clock to the end of the move; DeviceError (and a stop) past ``timeout_s``."""
        remaining = self.world.motion_end_s() - self.world.clock.now_s()
        if remaining <= 0:
            return
        if remaining > timeout_s:
            self.world.clock.sleep(timeout_s)
            self.stop()
            raise DeviceError(f"stage: still moving after {timeout_s:g} s; stopped")
        self.world.clock.sleep(remaining)

    def angle_deg(self) -> float:
        """The commanded motor position (an open-loop stepper has no encoder)."""
        return self._motor_deg

    def home(self, timeout_s: float = 600.0) -> None:
        """Go to the home switch (the true zero), clearing the accumulated positioning errors."""
        self.move_to(0.0)
        self.wait_until_stopped(timeout_s)
        self._actual_deg = 0.0
        self._motor_deg = 0.0
        self.world.add_move(_Move(self.world.clock.now_s(), self.world.actual_angle_deg(self.world.clock.now_s()), 0.0,
                                  self.spec.accel_deg_s2, self.spec.speed_deg_s, 0.0, 1.0, 1.0))

    def stop(self) -> None:
        """Stop where the shaft is now (the simulated stage stops instantly)."""
        now = self.world.clock.now_s()
        if not self.is_moving():
            return
        here = self.world.actual_angle_deg(now)
        self._actual_deg = here
        self._motor_deg = self._quantise(here)
        self.world.add_move(_Move(now, here, here, self.spec.accel_deg_s2, self.spec.speed_deg_s, 0.0, 1.0, 1.0))

    def true_angle_deg(self) -> float:
        """The actual shaft angle (simulation only)."""
        return self.world.actual_angle_deg(self.world.clock.now_s())

    def describe(self) -> dict:
        """Kind and spec."""
        return {"kind": "SimStage", "spec": self.spec.as_dict()}
