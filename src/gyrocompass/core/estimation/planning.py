"""Planning a north finding for a given gyro and stage: the schedule that reaches a target 2-sigma
in the least time, and what limits it.  Beyond the paper; the machinery of ``gyrocompass plan``.

The limit of any one-axis method for a gyro of angle random walk ``N`` is the white-noise bound
of a sensing axis held at east for the whole time ``T``: ``2-sigma = 2 N / (A sqrt(T))`` with
``A = Omega_e cos(lat)``, so the target ``s`` takes ``T_white = (2 N / (A s))^2``.  A real
schedule pays on top of it, and the plan says how much each part costs, as factors on the time:

- **dead time**: the stage's slew (a trapezoidal profile of its speed and acceleration) plus the
  settling after it, when nothing is measured: the schedule's time under white noise alone over
  ``T_white``;
- **flicker and random walk**: the full noise model over white noise alone, on the same schedule
  (:func:`~.bounds.cramer_rao_sequence`, the Cramer-Rao bound of the dwell means);
- **quadrant search**: the seek's first two pairs, a quarter turn apart (at 45 and 135 deg from
  east, a typical start), before it holds the axis at east;
- **positions off east**: indexing (N positions evenly round the circle, nothing steering) spends
  its time all round, where ``sin^2`` averages 1/2: about twice the time under white noise.

The settling is taken from the stage's transient where it is known: its ring-down
``amplitude exp(-t / tau) cos(2 pi f t)`` leaves a rate envelope ``2 pi f amplitude exp(-t/tau)``,
and the dwell starts once that is below :data:`SETTLED_SHARE` of the observable Earth rate.  A
stage that says a move is done only some time after its motion (the simulated stage waits out
its ring-down; a stepper's controller says so at its last step) has rung down that long already:
the settling discarded after it is the rest, and the dead time the slew, that wait and the rest.

Everything here is a bound for the schedule, not a promise of an estimator; ``plan --verify``
measures the winner by Monte Carlo.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG
from gyrocompass.core.estimation import bounds
from gyrocompass.core.estimation.noise_model import NoiseModel
from gyrocompass.core.estimation.prediction import NO_INFORMATION_DEG
from gyrocompass.core.physics.earth import check_latitude_deg, horizontal_earth_rate_rad_s
from gyrocompass.core.physics.motion import cruise_angle_deg, cruise_segments, leg_turn_deg, trapezoid, turn_gain

#: The settling ends when the ring-down's rate envelope is below this share of the Earth rate.
SETTLED_SHARE = 0.01
#: Dwells tried, s.
DWELLS_S = (20.0, 30.0, 45.0, 60.0, 90.0, 120.0, 180.0, 240.0, 300.0, 450.0, 600.0, 900.0, 1200.0)
#: The most dwells a candidate may hold (its bound needs their n x n covariance).
MAX_DWELLS = 4000
#: The schedules a plan searches: the seek's pairs held at east after a quarter-turn start, and
#: indexing's evenly spread positions.
PLAN_SCHEDULES = ("seek-pairs", "spread-pairs", "constant-rate")
#: Carouseling's turning rates tried, deg/s (those the stage can hold), and the turn of each mean.
CAROUSEL_RATES_DEG_S = (0.25, 0.5, 1.0, 2.0, 5.0, 10.0)
CAROUSEL_SEGMENT_DEG = 45.0
#: The most means a carousel candidate may hold (its bound factors their covariance: seconds at 1500).
MAX_CAROUSEL_MEANS = 1500


@dataclass(frozen=True)
class StageMotion:
    """What a plan needs of the stage: its slew profile and its ring-down after a move."""

    speed_deg_s: float
    accel_deg_s2: float
    settle_amplitude_deg: float = 0.0
    settle_time_constant_s: float = 0.0
    settle_frequency_hz: float = 0.0
    #: Whether its controller can be told a move's speed (a constant-rate turn), and how far it
    #: may turn before it must come back (the cable's travel, deg; 0: without end).
    turns_at_speed: bool = True
    travel_deg: float = 360.0
    #: How long after its motion the stage says a move is done, s (0: at the motion's end).
    done_after_motion_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("speed_deg_s", "accel_deg_s2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} = {v!r} must be a finite number > 0")
        for name in ("settle_amplitude_deg", "settle_time_constant_s", "settle_frequency_hz", "done_after_motion_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} = {v!r} must be a finite number >= 0")

    def slew_s(self, turn_deg: float) -> float:
        """A move of ``turn_deg`` at the profile's limits, s (:func:`~gyrocompass.core.physics.motion.trapezoid`,
        as the simulated stage moves)."""
        t_acc, t_cruise, _ = trapezoid(turn_deg, self.speed_deg_s, self.accel_deg_s2)
        return 2.0 * t_acc + t_cruise

    def settle_s(self, amplitude_rad_s: float) -> float:
        """How long the ring-down takes to fall below :data:`SETTLED_SHARE` of the Earth rate
        ``amplitude_rad_s`` (0 when the stage has none), from the motion's end."""
        peak = 2.0 * math.pi * self.settle_frequency_hz * self.settle_amplitude_deg * RAD_PER_DEG
        floor = SETTLED_SHARE * amplitude_rad_s
        if peak <= floor or self.settle_time_constant_s <= 0:
            return 0.0
        return self.settle_time_constant_s * math.log(peak / floor)

    def discard_s(self, amplitude_rad_s: float) -> float:
        """The settling to discard once the stage says a move is done: what is left of
        :meth:`settle_s` after :attr:`done_after_motion_s`."""
        return max(0.0, self.settle_s(amplitude_rad_s) - self.done_after_motion_s)


@dataclass(frozen=True)
class Candidate:
    """One schedule tried: its parameters, its bound's time to the target and what limits it.

    Times are s; ``time_to_target_s`` is None when the budget does not reach the target, and
    ``two_sigma_at_budget_deg`` says where it ends.  The factors multiply ``white_limit_s``.
    """

    protocol: str
    dwell_s: float
    settle_s: float
    dead_time_s: float
    time_to_target_s: float | None
    two_sigma_at_budget_deg: float
    dead_time_factor: float
    flicker_factor: float
    quadrant_factor: float
    limited_by: str
    positions: int | None = None
    off_east_factor: float = 1.0
    turn_rate_deg_s: float | None = None

    def as_dict(self) -> dict:
        """Plain JSON values (a 2-sigma of 180 deg or more, which says "anywhere on the circle", and
        factors that are not known, as null)."""
        d = asdict(self)
        if not d["two_sigma_at_budget_deg"] < NO_INFORMATION_DEG:
            d["two_sigma_at_budget_deg"] = None
        for key in ("dead_time_factor", "flicker_factor", "quadrant_factor", "off_east_factor"):
            if not math.isfinite(d[key]):
                d[key] = None
        return d


@dataclass(frozen=True)
class Plan:
    """The candidates, best first, with the white-noise limit they are measured against."""

    latitude_deg: float
    target_two_sigma_deg: float
    budget_s: float
    white_limit_s: float
    candidates: list[Candidate]

    def as_dict(self) -> dict:
        """Plain JSON values."""
        return {"latitude_deg": self.latitude_deg, "target_two_sigma_deg": self.target_two_sigma_deg,
                "budget_s": self.budget_s, "white_limit_s": self.white_limit_s,
                "candidates": [c.as_dict() for c in self.candidates]}


def white_limit_s(arw_rad_rts: float, amplitude_rad_s: float, target_two_sigma_rad: float) -> float:
    """The white-noise limit: the time an axis held at east needs for the target, s."""
    return (2.0 * arw_rad_rts / (amplitude_rad_s * target_two_sigma_rad)) ** 2


def seek_schedule(dwell_s: float, dead_time_s: float, duration_s: float, *, quadrant_start: bool) -> bounds.Schedule:
    """The seek's dwells: reversal pairs with the axis at east (stage angle 0 with the heading at
    90 deg), after ``best``'s quarter-turn start where ``quadrant_start``; as many as fit, each
    dwell after a dead time (the move to it)."""
    pairs = bounds.two_position_schedule(dwell_s, dead_time_s, duration_s)
    moved = bounds.Schedule(pairs.starts_s + dead_time_s, pairs.durations_s, pairs.angles_rad)
    return bounds.with_quarter_turn_start(moved) if quadrant_start else moved


def indexing_schedule(dwell_s: float, dead_time_s: float, duration_s: float, positions: int) -> bounds.Schedule:
    """Indexing's dwells: reversal pairs at ``j 360 / positions`` deg for ``j`` = 0 .. N/2 - 1 in
    turn, each dwell after a dead time."""
    cycle = dwell_s + dead_time_s
    n = int(duration_s // cycle)
    n -= n % 2
    pair, second = np.divmod(np.arange(n), 2)
    angles = (pair % (positions // 2)) * (2 * math.pi / positions) + math.pi * second
    return bounds.Schedule(dead_time_s + cycle * np.arange(n), np.full(n, float(dwell_s)), angles)


def carousel_schedule(rate_deg_s: float, segment_deg: float, travel_deg: float, accel_deg_s2: float, settle_s: float,
                      duration_s: float) -> bounds.Schedule:
    """Carouseling's means (:mod:`gyrocompass.experiments.carousel`): legs of ``travel_deg`` at
    ``rate_deg_s``, back and forth (0: one way, legs of ten turns), each cut after its ramp and
    ``settle_s`` into whole segments (:func:`~gyrocompass.core.physics.motion.cruise_segments`),
    as many as end within ``duration_s``."""
    turn = leg_turn_deg(travel_deg)
    first, count, seg = cruise_segments(turn, rate_deg_s, accel_deg_s2, settle_s, segment_deg)
    t_ramp = first - settle_s
    leg_s = leg_duration_s(turn, rate_deg_s, accel_deg_s2)
    if count < 1:
        return bounds.Schedule(np.zeros(0), np.zeros(0), np.zeros(0))
    starts, angles, dirs = [], [], []
    t, here, leg = 0.0, 0.0, 0
    while True:
        to = (travel_deg if leg % 2 == 0 else 0.0) if travel_deg > 0 else here + turn
        for k in range(count):
            a = t + first + k * seg
            if a + seg > duration_s:
                break
            starts.append(a)
            angles.append(cruise_angle_deg(here, to, rate_deg_s, t_ramp, first + (k + 0.5) * seg))
            dirs.append(1.0 if to >= here else -1.0)
        else:
            t, here, leg = t + leg_s, to, leg + 1
            continue
        break
    n = len(starts)
    return bounds.Schedule(np.array(starts), np.full(n, seg), np.radians(angles), np.full(n, turn_gain(rate_deg_s * seg)),
                           np.array(dirs))


def leg_duration_s(turn_deg: float, rate_deg_s: float, accel_deg_s2: float) -> float:
    """A leg's move from command to stop: its ramps and its cruise."""
    t_ramp, t_cruise, _ = trapezoid(turn_deg, rate_deg_s, accel_deg_s2)
    return 2.0 * t_ramp + t_cruise


def _limited_by(parts: dict[str, float]) -> str:
    known = {k: v for k, v in parts.items() if math.isfinite(v)}
    if not known:
        return "the budget (the bound does not reach the target)"
    if math.prod(known.values()) < 1.15:
        return "white noise"
    return max(known, key=lambda k: known[k])


@dataclass(frozen=True)
class _Context:
    """What every candidate of one plan shares."""

    model: NoiseModel
    white: NoiseModel  # the same gyro with white noise alone
    amplitude_rad_s: float
    target_rad: float
    white_limit_s: float
    settle_s: float
    dead_time_s: float
    budget_s: float
    stage: StageMotion | None = None

    def fits(self, dwell_s: float, dwells: int) -> bool:
        return (self.budget_s / (dwell_s + self.dead_time_s) <= MAX_DWELLS
                and self.budget_s >= dwells * (dwell_s + self.dead_time_s))

    #: per noise model, the dwell means' factor of the schedule times it was asked for last: the
    #: seek's schedule with and without its quarter-turn start, and indexing at 4, 8 and 16
    #: positions, share their times and are asked for one after another (half the plan's
    #: covariances and Choleskys)
    _last_factor: dict = field(default_factory=dict, compare=False, repr=False)

    def time_to(self, model: NoiseModel, schedule: bounds.Schedule, psi0_rad: float = math.pi / 2):
        times = (schedule.starts_s.tobytes(), schedule.durations_s.tobytes())
        last = self._last_factor.get(id(model))
        if last is None or last[0] != times:
            last = self._last_factor[id(model)] = (times, bounds.dwell_mean_factor(model, schedule.starts_s,
                                                                                    schedule.durations_s))
        return _time_to(model, schedule, self.amplitude_rad_s, self.target_rad, psi0_rad=psi0_rad, factor=last[1])


def _indexing_candidates(ctx: _Context, protocol: str, dwells_s, positions=(4, 8, 16)) -> list[Candidate]:
    """Indexing's candidates; whole cycles of evenly spread positions see every heading alike, so
    the bound is taken at heading 0."""
    out = []
    for dwell in dwells_s:  # (each dwell's schedules share their times: one factor for them)
        for n_pos in positions:
            if not ctx.fits(dwell, n_pos):
                continue
            sched = indexing_schedule(dwell, ctx.dead_time_s, ctx.budget_s, n_pos)
            t_full, end_2s = ctx.time_to(ctx.model, sched, psi0_rad=0.0)
            t_w, _ = ctx.time_to(ctx.white, sched, psi0_rad=0.0)
            dead_f = (dwell + ctx.dead_time_s) / dwell
            off_f = (t_w / (ctx.white_limit_s * dead_f)) if t_w else math.nan
            flick_f = (t_full / t_w) if (t_full and t_w) else math.nan
            limited = _limited_by({"dead time": dead_f, "flicker and random walk": flick_f, "positions off east": off_f})
            out.append(Candidate(protocol, float(dwell), ctx.settle_s, ctx.dead_time_s, t_full, end_2s * DEG_PER_RAD,
                                 dead_f, flick_f, 1.0, limited, positions=n_pos, off_east_factor=off_f))
    return out


def _carousel_candidates(ctx: _Context, protocol: str, dwells_s) -> list[Candidate]:
    """Carouseling's candidates, one per turning rate the stage can hold (none for a stage that
    cannot be told a speed); its means see every heading alike, so the bound is taken at 0.  Its
    dead time is a leg's ramps and settling (reported per leg)."""
    stage = ctx.stage
    if stage is None or not stage.turns_at_speed:
        return []
    out = []
    for rate in CAROUSEL_RATES_DEG_S:
        if rate > stage.speed_deg_s * (1 + 1e-9):
            continue
        # a fast turn's means are many: its bound is taken over the first MAX_CAROUSEL_MEANS
        horizon = min(ctx.budget_s, MAX_CAROUSEL_MEANS * CAROUSEL_SEGMENT_DEG / rate)
        sched = carousel_schedule(rate, CAROUSEL_SEGMENT_DEG, stage.travel_deg, stage.accel_deg_s2, ctx.settle_s,
                                  horizon)
        n = sched.starts_s.size
        if n < 4:
            continue
        t_full, end_2s = ctx.time_to(ctx.model, sched, psi0_rad=0.0)
        if horizon < ctx.budget_s:
            if t_full is None:
                continue  # not within the horizon: too many means to tell within the budget
            end_2s = math.inf  # its bound at the budget's end is not computed
        t_w, _ = ctx.time_to(ctx.white, sched, psi0_rad=0.0)
        span = float(sched.ends_s[-1])
        dead_f = span / float(sched.durations_s.sum())
        off_f = (t_w / (ctx.white_limit_s * dead_f)) if t_w else math.nan
        flick_f = (t_full / t_w) if (t_full and t_w) else math.nan
        limited = _limited_by({"dead time": dead_f, "flicker and random walk": flick_f, "positions off east": off_f})
        turn = leg_turn_deg(stage.travel_deg)
        _, count, seg = cruise_segments(turn, rate, stage.accel_deg_s2, ctx.settle_s, CAROUSEL_SEGMENT_DEG)
        dead = leg_duration_s(turn, rate, stage.accel_deg_s2) - count * seg  # a leg's time outside its means
        out.append(Candidate(protocol, float(sched.durations_s[0]), ctx.settle_s, dead, t_full, end_2s * DEG_PER_RAD,
                             dead_f, flick_f, 1.0, limited, off_east_factor=off_f, turn_rate_deg_s=rate))
    return out


def _seek_candidates(ctx: _Context, protocol: str, dwells_s) -> list[Candidate]:
    """The seek's candidates; the factors where the budget reached the target (a schedule that
    does not reach it is limited by whatever its final bound says)."""
    out = []
    for dwell in dwells_s:
        if not ctx.fits(dwell, 4):
            continue
        east = seek_schedule(dwell, ctx.dead_time_s, ctx.budget_s, quadrant_start=False)
        t_full, end_2s = ctx.time_to(ctx.model, bounds.with_quarter_turn_start(east))
        t_east, _ = ctx.time_to(ctx.model, east)
        t_white_sched, _ = ctx.time_to(ctx.white, east)
        dead_f = (t_white_sched / ctx.white_limit_s) if t_white_sched else math.nan
        flick_f = (t_east / t_white_sched) if (t_east and t_white_sched) else math.nan
        quad_f = (t_full / t_east) if (t_full and t_east) else math.nan
        limited = _limited_by({"dead time": dead_f, "flicker and random walk": flick_f, "quadrant search": quad_f})
        out.append(Candidate(protocol, float(dwell), ctx.settle_s, ctx.dead_time_s, t_full, end_2s * DEG_PER_RAD,
                             dead_f, flick_f, quad_f, limited))
    return out


def _time_to(model: NoiseModel, schedule: bounds.Schedule, amplitude_rad_s: float, target_rad: float, *,
             psi0_rad: float = math.pi / 2, factor: np.ndarray | None = None) -> tuple[float | None, float]:
    """When the bound first reaches the target (the end of that pair, or of that mean where they
    are taken while turning), and its 2-sigma at the end, rad."""
    if schedule.starts_s.size < 4:
        return None, math.inf
    every = 1 if schedule.directions is not None else 2
    crb = bounds.cramer_rao_sequence(model, schedule, psi0_rad=psi0_rad, amplitude_rad_s=amplitude_rad_s,
                                     factor=factor)[every - 1::every]
    two_sigma = 2.0 * np.sqrt(crb)
    ends = schedule.ends_s[every - 1::every]
    hit = np.flatnonzero(np.isfinite(two_sigma) & (two_sigma <= target_rad))
    return (float(ends[hit[0]]) if hit.size else None), float(two_sigma[-1])


def _white_only(model: NoiseModel) -> NoiseModel:
    spec = model.spec.with_changes(bias_instability_deg_h=0.0, rrw_deg_h_rth=0.0, gm_bias_sd_deg_s=0.0,
                                   rate_ramp_deg_h2=0.0, temp_coeff_deg_s_per_c=0.0)
    return NoiseModel(spec)


def plan_schedules(model: NoiseModel, stage: StageMotion, *, latitude_deg: float, target_two_sigma_deg: float,
                   budget_s: float, settle_s: float | None = None, dwells_s=DWELLS_S,
                   protocols: dict[str, str] | None = None) -> Plan:
    """Every dwell of ``dwells_s`` for each schedule of ``protocols`` (the experiment's name to
    its schedule of :data:`PLAN_SCHEDULES`; default the seek's alone, named ``seek``), the
    settling from the stage's ring-down unless ``settle_s`` is given; the candidates sorted by
    their time to the target (those that do not reach it last, by their final 2-sigma).

    Raises
    ------
    ValueError
        For a latitude at a pole, a target or budget that is not > 0, or a gyro without angle
        random walk (no white-noise limit to plan against).
    """
    lat = check_latitude_deg(latitude_deg)
    if not (math.isfinite(target_two_sigma_deg) and target_two_sigma_deg > 0):
        raise ValueError(f"target_two_sigma_deg={target_two_sigma_deg!r} must be > 0")
    if not (math.isfinite(budget_s) and budget_s > 0):
        raise ValueError(f"budget_s={budget_s!r} must be > 0")
    arw = model.spec.arw_deg_rts * RAD_PER_DEG
    if not arw > 0:
        raise ValueError(f"{model.spec.name}: no angle random walk in its noise model, so no white-noise limit to plan "
                         "against; give the sensor's measured noise")
    a = float(horizontal_earth_rate_rad_s(lat * RAD_PER_DEG))
    target = target_two_sigma_deg * RAD_PER_DEG
    protocols = {"seek": "seek-pairs"} if protocols is None else protocols
    unknown = [v for v in protocols.values() if v not in PLAN_SCHEDULES]
    if unknown:
        raise ValueError(f"schedule {unknown[0]!r} is unknown; a plan searches {', '.join(PLAN_SCHEDULES)}")
    settle = stage.discard_s(a) if settle_s is None else float(settle_s)
    ctx = _Context(model, _white_only(model), a, target, white_limit_s(arw, a, target), settle,
                   stage.slew_s(180.0) + stage.done_after_motion_s + settle, float(budget_s), stage)
    candidates = {"seek-pairs": _seek_candidates, "spread-pairs": _indexing_candidates,
                  "constant-rate": _carousel_candidates}
    out: list[Candidate] = []
    for name, schedule in protocols.items():
        out += candidates[schedule](ctx, name, dwells_s)
    out.sort(key=lambda c: (c.time_to_target_s is None, c.time_to_target_s or 0.0, c.two_sigma_at_budget_deg))
    return Plan(lat, float(target_two_sigma_deg), float(budget_s), ctx.white_limit_s, out)
