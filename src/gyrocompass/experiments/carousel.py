"""``carousel``: the heading from a gyro turned at a constant rate (carouseling, beyond the paper).

The stage turns at ``turn_rate_deg_s`` and the gyro's mean is taken over every ``segment_deg`` of
the turn; it turns ``travel_deg`` one way, then as far back, and so on (the cable's travel: a
wired gyro cannot wind up for hours), or, with ``travel_deg = 0``, one way without end (a stage
with a slip ring).  A travel under a turn (e.g. 180 deg) swings the axis back and forth over
part of the circle (maytagging).  A segment's mean of the Earth's rate, over the angles ``theta_a .. theta_b``
(``Delta = theta_b - theta_a``), is

``A mean(cos(psi + theta)) = A sin(Delta / 2) / (Delta / 2) cos(psi + theta_mid)``

(eq. 2 averaged over the turn), so every segment is a dwell of the generalised least squares fit
of :mod:`~gyrocompass.core.estimation.gls` at its middle angle with that gain: the Earth's rate
fitted in angle, the drift (bias, temperature, flicker, random walk) in time under the sensor's
whole noise model.  What the turn itself adds: the gyro sees ``-omega sin(m) + c omega`` of the
stage's rate ``omega`` (``m`` the sensing axis' elevation above the stage's plane, ``c`` its
cross-axis sensitivity; the stage axis' tilt does not enter, :meth:`~gyrocompass.devices.sim.world.SimWorld.input_rate_deg_s`).
That is a constant while the turn keeps its direction (the fit's bias takes it) and changes sign
with it: back and forth, the fit takes it as a third nuisance, the turn's own bias.  Nothing
steers and every angle is visited, so the quadrant settles by itself within the first turn.

What it costs and what it buys, against the seek: its time is spread round the circle, where on
average ``sin^2 = 1/2``, so under white noise it needs twice the seek's time at east (as
indexing does); it has no dead time but one ramp and ``settle_s`` per leg, and it moves the
Earth's signal to the turn's frequency, above a flicker-dominated gyro's drift.  Each leg starts
after the stage's ramp to the rate (from its acceleration, :meth:`~gyrocompass.devices.interfaces.TurnsAtSpeed.motion_limits`)
and ``settle_s``; the leg's cruise is cut into whole segments of at least ``segment_deg``.  The
stage's angle during the cruise is the commanded profile's (an open-loop stepper's: exact in
steps, the host clock's latency an offset ``omega dt`` that changes sign with the direction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from gyrocompass.core.conventions import MAX_ANGLE_DEG, RAD_PER_DEG
from gyrocompass.core.estimation.estimator_registry import make_estimator
from gyrocompass.core.estimation.gls import GLSEstimator, heading_fields
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.core.estimation.noise_model import paper_ekf_tuning
from gyrocompass.core.physics.motion import ONE_WAY_LEG_DEG, cruise_angle_deg, cruise_segments, turn_gain
from gyrocompass.core.records.samples import PHASE_MOVING, PHASE_SETTLING
from gyrocompass.devices.interfaces import DeviceError, Rig, TurnsAtSpeed
from gyrocompass.experiments.base import (HEADING, BestFitResult, ConfigError, Experiment, ExperimentConfig, RunState,
                                          StepOutput, _finite)
from gyrocompass.experiments.measuring import StepRecorder, dwell

#: The estimator every segment feeds.
ESTIMATOR = "best"
#: The roles of a segment: turned clockwise (+1) or anticlockwise (-1).
DIRECTIONS = {"cw": 1.0, "ccw": -1.0}


@dataclass(frozen=True, kw_only=True)
class CarouselConfig(ExperimentConfig):
    """The carousel's configuration: the rate, the segment of each mean, the travel of a leg."""

    experiment = "carousel"
    unused = ("dwell_s",)
    turn_rate_deg_s: float = 1.0
    segment_deg: float = 45.0
    travel_deg: float = 360.0
    settle_s: float = 5.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _finite("turn_rate_deg_s", self.turn_rate_deg_s, low=0.0, low_open=True, unit="deg/s")
        if _finite("segment_deg", self.segment_deg, low=0.0, low_open=True, unit="deg") > 180.0:
            raise ConfigError("segment_deg", self.segment_deg, "must be at most 180 deg (a mean over a whole turn "
                              "holds no heading)")
        travel = _finite("travel_deg", self.travel_deg, low=0.0, unit="deg")
        if travel > MAX_ANGLE_DEG:  # (no stage turns that far; the legs' count overflowed)
            raise ConfigError("travel_deg", self.travel_deg, f"must be at most {MAX_ANGLE_DEG:g} deg")
        least = 2.0 * self.segment_deg + self.turn_rate_deg_s * self.settle_s
        if 0.0 < travel < least:
            raise ConfigError("travel_deg", self.travel_deg,
                              f"must be 0 (one way) or hold two segments of {self.segment_deg:g} deg after a leg's "
                              f"{self.settle_s:g}-s settling: at least {least:g} deg")
        if self.duration_s < 4.0 * self.segment_deg / self.turn_rate_deg_s:
            raise ConfigError("duration_s", self.duration_s,
                              f"is shorter than the 4 segments of {self.segment_deg / self.turn_rate_deg_s:g} s that one "
                              "carousel estimate needs")


@dataclass
class CarouselState(RunState):
    """The leg under way (``[t_command_s, from_deg, to_deg, t_ramp_s, cruise_start_s, cruise_end_s,
    segment_s]``, None between legs), the legs ended (their parity is the next one's direction),
    the segments and the reversals between them (counted from the segments, as a replay counts
    them), the direction of the last segment and the estimator (None before the first segment)."""

    leg: list[float] | None = None
    legs: int = 0
    segments: int = 0
    reversals: int = 0
    last_role: str | None = None
    estimator: GLSEstimator | None = None


@dataclass(frozen=True)
class CarouselResult(BestFitResult):
    """The heading of the stage zero with its 2-sigma, and what the fit left out."""

    segments: int
    legs: int
    elapsed_s: float
    turn_rate_deg_s: float
    travel_deg: float
    protocol: str = "carousel"


def segment_span_deg(d: Dwell, turn_rate_deg_s: float) -> float:
    """The turn a segment's mean stands for: each of its ``n`` samples stands for ``1/fs`` about its
    time, so the span is the rate times ``(t_end - t_start) n / (n - 1)``."""
    span_s = d.t_end_s - d.t_start_s
    if d.n > 1:
        span_s *= d.n / (d.n - 1)
    return turn_rate_deg_s * span_s


class Carousel(Experiment[CarouselConfig, CarouselState]):
    """A constant-rate turn, back and forth within the travel (see the module notes)."""

    name = "carousel"
    config_type = CarouselConfig
    default_duration_s = 8 * 3600.0
    quantity = HEADING
    plan_schedule = "constant-rate"

    def __init__(self, config: CarouselConfig) -> None:
        super().__init__(config)
        c = config
        self.tuning = paper_ekf_tuning(c.noise_model, latitude_rad=c.latitude_deg * RAD_PER_DEG,
                                       dwell_s=c.segment_deg / c.turn_rate_deg_s,
                                       stage_position_sd_deg=c.stage_position_sd_deg)

    def _new_estimator(self) -> GLSEstimator:
        est = make_estimator(ESTIMATOR, self.tuning, model=self.config.noise_model,
                             stage_position_sd_deg=self.config.stage_position_sd_deg)
        assert isinstance(est, GLSEstimator)
        est.start(0.0, math.pi**2, 0.0)
        return est

    # ---------------------------------------------------------------- state
    def initial_state(self, t0_s: float) -> CarouselState:
        """Before the first leg."""
        return CarouselState(t0_s=t0_s, now_s=t0_s)

    def state_to_dict(self, state: CarouselState) -> dict[str, Any]:
        """Plain values."""
        return {**state.run_dict(), "leg": state.leg, "legs": state.legs, "segments": state.segments,
                "reversals": state.reversals, "last_role": state.last_role,
                "estimator_state": None if state.estimator is None else state.estimator.state_dict()}

    def state_from_dict(self, d: dict[str, Any]) -> CarouselState:
        """Read back, checked."""
        st = CarouselState(**RunState.run_fields(d))
        try:
            leg = d["leg"]
            st.leg = None if leg is None else [float(v) for v in leg]
            st.legs, st.segments, st.reversals = int(d["legs"]), int(d["segments"]), int(d["reversals"])
            st.last_role = d["last_role"]
            saved = d["estimator_state"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"carousel: malformed state ({exc})") from None
        if st.leg is not None and len(st.leg) != 7:
            raise ValueError("carousel: malformed state (a leg has 7 numbers)")
        if st.last_role not in (None, *DIRECTIONS):
            raise ValueError(f"carousel: malformed state (last_role={st.last_role!r})")
        if saved is not None:
            st.estimator = self._new_estimator()
            st.estimator.load_state_dict(saved)  # it checks its own
        return st

    # ---------------------------------------------------------------- running
    def _start_leg(self, rig: Rig, state: CarouselState, rec: StepRecorder) -> None:
        """Command the next leg at the turn rate, wait out its ramp and ``settle_s``, and cut its
        cruise into whole segments."""
        c = self.config
        stage = rig.stage
        if not isinstance(stage, TurnsAtSpeed):
            raise DeviceError(f"carousel: the rig's stage ({type(stage).__name__}) cannot be told a speed, so it "
                              "cannot turn at a constant rate")
        top, accel = stage.motion_limits()
        if c.turn_rate_deg_s > top * (1 + 1e-9):
            raise DeviceError(f"carousel: turn_rate_deg_s={c.turn_rate_deg_s:g} is beyond the stage's top speed "
                              f"{top:g} deg/s")
        here = stage.angle_deg()
        if c.travel_deg == 0.0:
            to = here + ONE_WAY_LEG_DEG
        else:  # even legs clockwise to the travel's end, odd ones back to 0 (a resumed leg goes on)
            to = c.travel_deg if state.legs % 2 == 0 else 0.0
            if abs(to - here) < c.segment_deg:  # placed again at the end it was heading for
                state.legs += 1
                to = c.travel_deg if state.legs % 2 == 0 else 0.0
        t_cmd = rig.clock.now_s()
        stage.move_at(to, c.turn_rate_deg_s)
        first, count, segment_s = cruise_segments(to - here, c.turn_rate_deg_s, accel, c.settle_s, c.segment_deg)
        if count < 1:
            stage.stop()
            raise DeviceError(f"carousel: a leg from {here:g} to {to:g} deg cruises too short a time after its "
                              f"{c.settle_s:g} s settling for a segment of {c.segment_deg:g} deg")
        start = t_cmd + first
        state.leg = [t_cmd, here, to, first - c.settle_s, start, start + count * segment_s, segment_s]
        rig.clock.sleep(start - rig.clock.now_s())
        rec.add_block(rig.gyro.read(), here, PHASE_SETTLING)

    def _end_leg(self, rig: Rig, state: CarouselState, rec: StepRecorder, *, stop: bool = False) -> None:
        """Let the leg run out (or, with ``stop``, stop it: the run's end) and record its move."""
        leg = state.leg
        assert leg is not None
        if stop:
            rig.stage.stop()
        rig.stage.wait_until_stopped(600.0)
        after = rig.stage.angle_deg()
        rec.add_block(rig.gyro.read(), after, PHASE_MOVING)
        rec.moves.append({"t_start_s": leg[0], "t_end_s": rig.clock.now_s(), "commanded_deg": leg[2],
                          "read_back_before_deg": leg[1], "read_back_after_deg": after})
        state.leg = None
        state.legs += 1

    def angle_at(self, leg: list[float], t_s: float) -> float:
        """The commanded angle of the leg at time ``t_s`` of its cruise, deg."""
        t_cmd, here, to, t_ramp = leg[:4]
        return cruise_angle_deg(here, to, self.config.turn_rate_deg_s, t_ramp, t_s - t_cmd)

    def step(self, rig: Rig, state: CarouselState) -> StepOutput:
        """One segment of the turn (starting a leg first where none is under way)."""
        rec = StepRecorder(last_temperature_c=state.last_temperature_c)
        leg = state.leg
        if leg is not None:
            over = rig.clock.now_s() + leg[6] > leg[5] + 1e-6  # no whole segment left in its cruise
            if not rig.stage.is_moving():
                # stopped under way: a resumed session whose stage was placed again; the leg
                # begins again from here toward the same end, unless its cruise was over
                state.leg, state.legs = None, state.legs + (1 if over else 0)
            elif over:
                self._end_leg(rig, state, rec)
        if state.leg is None:
            self._start_leg(rig, state, rec)
        leg = state.leg
        assert leg is not None
        d = dwell(rig, rec, leg[6])
        middle = self.angle_at(leg, 0.5 * (d.t_start_s + d.t_end_s))
        d = replace(d, stage_angle_deg=middle)
        role = "cw" if leg[2] >= leg[1] else "ccw"
        rec.dwells[-1] = {**d.as_dict(), "role": role}
        estimate = self.feed_dwell(state, d, role)
        state.last_temperature_c = rec.last_temperature_c
        now = rig.clock.now_s()
        state.now_s = now
        state.step += 1
        next_end = now + leg[6] if now + leg[6] <= leg[5] + 1e-6 else now + self.config.settle_s + leg[6]
        if next_end - state.t0_s > self.config.duration_s + 1e-6:
            state.done = True  # the next segment would not end within the budget
            self._end_leg(rig, state, rec, stop=True)
            state.now_s = rig.clock.now_s()
        return StepOutput(rec.columns(), rec.moves, rec.dwells, estimate)

    def consume(self, state: CarouselState, dwell: Dwell, role: str) -> dict[str, Any] | None:
        """A segment: a dwell of the fit at its middle angle with its turn's gain and direction."""
        if role not in DIRECTIONS:
            raise ValueError(f"carousel: a segment's role is cw or ccw, not {role!r}")
        if state.estimator is None:
            state.estimator = self._new_estimator()
        est = state.estimator
        if state.last_role is not None and role != state.last_role:
            est.moves += 1  # a reversal: one move of the stage's positioning error
            state.reversals += 1
        state.last_role = role
        gain = turn_gain(segment_span_deg(dwell, self.config.turn_rate_deg_s))
        est.add_dwell(dwell, dwell.stage_angle_deg * RAD_PER_DEG, gain=gain, direction=DIRECTIONS[role])
        state.segments += 1
        report = est.estimate()
        if report is None:
            return None
        return {"t_s": dwell.t_end_s - state.t0_s, "heading_deg": report.heading_deg,
                "heading_sd_deg": report.two_sigma_deg / 2.0}

    def status(self, state: CarouselState) -> str:
        """Segments and legs so far."""
        return f"segment {state.segments}, leg {state.legs + 1}"

    def result(self, state: CarouselState) -> CarouselResult:
        """The heading after every segment."""
        c = self.config
        base: dict[str, Any] = dict(segments=state.segments, legs=state.reversals + (1 if state.segments else 0),
                    elapsed_s=self.elapsed_s(state), turn_rate_deg_s=c.turn_rate_deg_s, travel_deg=c.travel_deg)
        fields = None if state.estimator is None else heading_fields(state.estimator, state.t0_s)
        if fields is None:
            return CarouselResult(**base, note="no heading yet: the fit needs segments at three angles or more")
        return CarouselResult(**base, **fields)
