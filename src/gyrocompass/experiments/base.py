"""What every experiment is: a typed configuration, a typed state, and a step.

An experiment is written once against a :class:`~gyrocompass.devices.interfaces.Rig` and never
asks what kind of rig it has.  Each :meth:`Experiment.step` measures one dwell (or one block of
a static recording) and hands it to :meth:`Experiment.feed_dwell`, which prepares it (flagged
samples, tilt) for :meth:`Experiment.consume`, the experiment's own estimation; a replay feeds
the recorded dwells through the same :meth:`~Experiment.feed_dwell`, so it reproduces the
live estimate by construction.  The state holds what a resume needs (filter states, the stage
angle the heading refers to, the pair in progress), never the history: what each step added
goes into its record (:attr:`StepOutput.estimate`).  Experiments never print, never write
files, and know no command-line flag.

An experiment also answers every question the layers above would otherwise ask by its name
(what its result estimates and in which unit, whether it needs the stage zero's known heading,
which estimators a replay may re-estimate it with, its figures, its campaign series, the
schedule a prediction models): a new protocol is one module and one line of
:mod:`.registry`, and nothing outside ``experiments/`` compares a protocol's name.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from collections.abc import Collection
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from gyrocompass.core.conventions import SECONDS_PER_HOUR, wrap_deg_180
from gyrocompass.core.physics.earth import check_latitude_deg
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.core.estimation.noise_model import NoiseModel
from gyrocompass.core.physics.gyro_model import GyroSpec
from gyrocompass.core.physics.tilt import TiltSums, heading_error_bound_deg, tilt_pickup_deg_s_per_g
from gyrocompass.devices.interfaces import Rig
from gyrocompass.experiments.measuring import StepRecorder, measure_at


class SparseResult:
    """A protocol's typed result (a dataclass) whose JSON leaves its absent values out: seek,
    sweep and indexing report what they have found and nothing for what they have not."""

    def as_dict(self) -> dict[str, Any]:
        """The result's JSON object (absent values left out)."""
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass(frozen=True, kw_only=True)
class BestFitResult(SparseResult):
    """The fields of a result whose heading is ``best``'s fit (indexing, carousel:
    :func:`~gyrocompass.core.estimation.gls.heading_fields`), after the protocol's own."""

    heading_deg: float | None = None
    heading_two_sigma_deg: float | None = None
    estimator: str = "best"
    excluded_dwells: int | None = None
    quadrant_ambiguous: bool | None = None
    note: str | None = None


@dataclass(frozen=True)
class Quantity:
    """What an experiment's result estimates, as its JSON, its records and its figures name it.

    Attributes
    ----------
    label : str
        What it is, for people (``heading of the stage zero``).
    unit : str
        Its unit as shown (``deg``, ``deg/s``).
    value_key, two_sigma_key : str
        Its keys in the result's JSON.
    sd_key : str
        The key of its 1-sigma in each step's estimate (the estimate itself under ``value_key``).
    reference_key : str
        The key of what it is compared with in a (scored) result: the simulated truth, or the
        theory.
    reference_label : str
        That reference, for people.
    is_angle : bool
        An angle: an error wraps to [-180, 180) deg.
    """

    label: str
    unit: str
    value_key: str
    two_sigma_key: str
    sd_key: str
    reference_key: str
    reference_label: str
    is_angle: bool

    @property
    def key_unit(self) -> str:
        """The unit as the end of a JSON key (``deg``, ``deg_s``)."""
        return self.unit.replace("/", "_")

    def error(self, value: Any, reference: Any) -> float:
        """``value - reference`` (wrapped for an angle); NaN where either is not a finite number."""
        try:
            v, r = float(value), float(reference)
        except (TypeError, ValueError):
            return math.nan
        if not (math.isfinite(v) and math.isfinite(r)):
            return math.nan
        return float(wrap_deg_180(v - r)) if self.is_angle else v - r

    def reference(self, result: dict[str, Any], true_heading_deg: float | None) -> float | None:
        """What the quantity is compared with: the (scored) result's reference, else, for an
        angle, the simulated truth where it is known (a session not ended yet has no result)."""
        ref = result.get(self.reference_key)
        if isinstance(ref, (int, float)) and not isinstance(ref, bool):
            return float(ref)
        return true_heading_deg if self.is_angle else None

    def result_error(self, result: dict[str, Any]) -> float:
        """A scored result's error against its reference (NaN without either)."""
        return self.error(result.get(self.value_key), result.get(self.reference_key))

    def series(self, estimates: list[dict[str, Any]]) -> list[list[float]]:
        """``[t_s, value, sd]`` of every step estimate that carries the quantity."""
        return [[float(e["t_s"]), float(e[self.value_key]), float(e[self.sd_key])] for e in estimates
                if isinstance(e.get(self.value_key), (int, float)) and isinstance(e.get(self.sd_key), (int, float))]


#: The heading of the stage zero (seek, sweep), against the simulated truth.
HEADING = Quantity("heading of the stage zero", "deg", "heading_deg", "heading_two_sigma_deg", "heading_sd_deg",
                   "true_heading_deg", "true heading (simulated)", True)
#: The observable Earth rate ``Omega_e cos(lat)`` (earth-rate), against the theory.
EARTH_RATE = Quantity("observable Earth rate", "deg/s", "earth_rate_deg_s", "earth_rate_two_sigma_deg_s",
                      "earth_rate_sd_deg_s", "theoretical_earth_rate_deg_s", "theoretical Omega_e cos(lat)", False)


@dataclass(frozen=True)
class Figure:
    """A figure an experiment asks its report for: plain data, drawn by the report.

    Attributes
    ----------
    kind : str
        Which drawing: ``estimate`` (a quantity against time with its 2-sigma band, and its error
        where a truth is known), ``estimators`` (several heading estimators side by side),
        ``innovations`` (a filter's NIS against its bound), ``sine`` (differenced rates against
        stage angle with a fitted sine).
    caption : str
        The figure's caption.
    data : dict
        What the drawing takes (see :mod:`gyrocompass.analysis.report`).
    """

    kind: str
    caption: str
    data: dict[str, Any]


class ConfigError(ValueError):
    """A configuration value that cannot be used: names the field, its value and what is allowed.

    Attributes
    ----------
    field : str
        The configuration field (the command line maps it to its flag).
    value : object
        The value given.
    requirement : str
        What is allowed, e.g. ``must be > 0 s``.
    """

    def __init__(self, field: str, value: Any, requirement: str) -> None:
        self.field, self.value, self.requirement = field, value, requirement
        super().__init__(f"{field}={value!r} {requirement}")


def _finite(name: str, value: float, *, low: float | None = None, low_open: bool = False, unit: str = "") -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(name, value, f"must be a number{' (' + unit + ')' if unit else ''}") from None
    if not math.isfinite(v):
        raise ConfigError(name, value, f"must be finite{' (' + unit + ')' if unit else ''}")
    if low is not None and (v < low or (low_open and v == low)):
        raise ConfigError(name, value, f"must be {'>' if low_open else '>='} {low:g}{' ' + unit if unit else ''}")
    return v


@dataclass(frozen=True, kw_only=True)
class ExperimentConfig:
    """What every experiment is told.

    Attributes
    ----------
    latitude_deg : float
        Latitude of the lab, deg (not a pole).
    sensor : GyroSpec
        The gyro's noise model the estimators are tuned with (the user's knowledge of the gyro;
        on a simulated rig it may differ from the simulated gyro).
    dwell_s : float
        Averaging time at each position, s (> 0).
    settle_s : float
        Discarded after every move, s (>= 0).
    duration_s : float
        Time budget, s; at least the dwells one estimate needs.
    stage_position_sd_deg : float
        The stage's random positioning error per move, deg, for the filters' Q.
    tilt_compensation : bool
        Remove from every dwell mean what the rotation axis' tilt adds (the vertical Earth rate
        and the g-sensitivity through the sensing axis' elevation, from the dwell's accelerometer
        mean: :func:`~gyrocompass.core.physics.tilt.tilt_pickup_deg_s_per_g`) before the estimation; it
        acts only on dwells that carry the accelerometer's means.
    """

    #: Dwells in the shortest run that gives an estimate.
    min_dwells: ClassVar[int] = 0
    experiment: ClassVar[str] = ""
    #: Fields of the base that this experiment has no use for: a flag that sets one is refused.
    unused: ClassVar[tuple[str, ...]] = ()

    latitude_deg: float
    sensor: GyroSpec
    dwell_s: float = 300.0
    settle_s: float = 10.0
    duration_s: float = 8 * SECONDS_PER_HOUR
    stage_position_sd_deg: float = 0.005
    tilt_compensation: bool = True

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "latitude_deg", check_latitude_deg(self.latitude_deg))
        except ValueError as exc:
            text = str(exc)
            raise ConfigError("latitude_deg", self.latitude_deg, text.split(" ", 1)[1] if " " in text else text) from None
        if not isinstance(self.sensor, GyroSpec):
            raise ConfigError("sensor", self.sensor, "must be a GyroSpec")
        _finite("dwell_s", self.dwell_s, low=0.0, low_open=True, unit="s")
        _finite("settle_s", self.settle_s, low=0.0, unit="s")
        _finite("duration_s", self.duration_s, low=0.0, low_open=True, unit="s")
        _finite("stage_position_sd_deg", self.stage_position_sd_deg, low=0.0, unit="deg")
        if not isinstance(self.tilt_compensation, bool):
            raise ConfigError("tilt_compensation", self.tilt_compensation, "must be true or false")
        need = self.min_dwells
        if self.duration_s < need * self.dwell_s:
            raise ConfigError("duration_s", self.duration_s,
                              f"is shorter than the {need} dwells of {self.dwell_s:g} s that one {self.experiment} "
                              "estimate needs")

    @property
    def noise_model(self) -> NoiseModel:
        """The estimators' noise model of the gyro."""
        return NoiseModel(self.sensor)

    def replace(self, **changes: Any) -> ExperimentConfig:
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON values (the session header keeps them)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["sensor"] = self.sensor.as_dict()
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ExperimentConfig:
        """The configuration :meth:`as_dict` wrote; ValueError when malformed."""
        if not isinstance(d, dict):
            raise ValueError("the experiment configuration is not a table")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown configuration key {unknown[0]!r}")
        try:
            return cls(**{**d, "sensor": GyroSpec.from_dict(d["sensor"])})
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed configuration ({exc})") from None


@dataclass
class RunState:
    """Bookkeeping every experiment's state carries: the clock at start and now, the steps done,
    the end flag and the last temperature reading (the forward fill of the next step)."""

    t0_s: float
    now_s: float
    step: int = 0
    done: bool = False
    last_temperature_c: float = math.nan
    flagged_samples: int = 0
    flagged_dwells: int = 0
    tilt: TiltSums = field(default_factory=TiltSums)
    #: When the last whole pair (or dwell) of a dwelling protocol ended, s (None: none yet, the start)
    pair_ended_s: float | None = None

    def run_dict(self) -> dict[str, Any]:
        """These fields as plain values."""
        return {"t0_s": self.t0_s, "now_s": self.now_s, "step": self.step, "done": self.done,
                "last_temperature_c": self.last_temperature_c, "flagged_samples": self.flagged_samples,
                "flagged_dwells": self.flagged_dwells, "tilt": self.tilt.to_list(), "pair_ended_s": self.pair_ended_s}

    @staticmethod
    def run_fields(d: dict[str, Any]) -> dict[str, Any]:
        """These fields read back from :meth:`run_dict`; ValueError when malformed."""
        try:
            out = {"t0_s": float(d["t0_s"]), "now_s": float(d["now_s"]), "step": d["step"], "done": d["done"],
                   "last_temperature_c": float(d["last_temperature_c"]), "flagged_samples": d["flagged_samples"],
                   "flagged_dwells": d["flagged_dwells"]}
            # a state written before the accelerometer was recorded has no tilt sums
            out["tilt"] = TiltSums.from_list(d["tilt"]) if "tilt" in d else TiltSums()
            ended = d.get("pair_ended_s")
            out["pair_ended_s"] = None if ended is None else float(ended)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"malformed state ({exc})") from None
        for key in ("flagged_samples", "flagged_dwells"):
            if isinstance(out[key], bool) or not isinstance(out[key], int) or out[key] < 0:
                raise ValueError(f"malformed state ({key}={out[key]!r})")
        if not (math.isfinite(out["t0_s"]) and math.isfinite(out["now_s"]) and out["now_s"] >= out["t0_s"]):
            raise ValueError(f"malformed state (times t0_s={out['t0_s']}, now_s={out['now_s']})")
        if isinstance(out["step"], bool) or not isinstance(out["step"], int) or out["step"] < 0:
            raise ValueError(f"malformed state (step={out['step']!r})")
        if not isinstance(out["done"], bool):
            raise ValueError(f"malformed state (done={out['done']!r})")
        ended = out["pair_ended_s"]
        if ended is not None and not (math.isfinite(ended) and out["t0_s"] <= ended <= out["now_s"]):
            raise ValueError(f"malformed state (pair_ended_s={ended})")
        return out


@dataclass
class StepOutput:
    """What one step measured and added.

    Attributes
    ----------
    samples : dict of str to ndarray
        The step's rows (:data:`~gyrocompass.core.records.samples.STEP_COLUMNS`).
    moves : list of dict
        Every move, as commanded and as read back.
    dwells : list of dict
        The dwell of the step (at most one), with its role in the experiment.
    estimate : dict or None
        What the step added to the estimate (a new heading, an Earth rate), plain values.
    """

    samples: dict[str, np.ndarray]
    moves: list[dict[str, Any]] = field(default_factory=list)
    dwells: list[dict[str, Any]] = field(default_factory=list)
    estimate: dict[str, Any] | None = None


@dataclass(frozen=True)
class Finished:
    """How an experiment ended: its protocol's typed result, the rotation axis' tilt the dwells'
    accelerometer means gave, and the samples flagged (saturated or faulty, left out of the
    means).  Turned into JSON once, by :meth:`as_dict`, at the edge.

    Attributes
    ----------
    result : object
        The protocol's typed result (a ``SeekResult``, ...; with ``as_dict()``).
    tilt : dict or None
        The tilt summary (:meth:`Experiment.tilt_summary`), None without three stage angles.
    flagged_samples, flagged_dwells : int
        Samples left out of the means, and the dwells they were in.
    """

    result: Any
    tilt: dict[str, Any] | None = None
    flagged_samples: int = 0
    flagged_dwells: int = 0

    @property
    def warning(self) -> str | None:
        """The result's own warning and, where samples were flagged, one line about them."""
        own = getattr(self.result, "warning", None)
        if not self.flagged_samples:
            return own
        note = (f"{self.flagged_samples} samples in {self.flagged_dwells} dwells were flagged (saturated or "
                "faulty) and left out of the means: check the sensor's range and its connection")
        return f"{own}; {note}" if own else note

    def as_dict(self) -> dict[str, Any]:
        """The result's JSON object, with the tilt, the flagged counts and the warning."""
        out = self.result.as_dict()
        if self.tilt is not None:
            out["tilt"] = self.tilt
        if self.flagged_samples:
            out["flagged_samples"] = self.flagged_samples
            out["flagged_dwells"] = self.flagged_dwells
            out["warning"] = self.warning
        return out


C = TypeVar("C", bound=ExperimentConfig)
S = TypeVar("S", bound=RunState)


def next_pair_overruns(now_s, last_pair_end_s, t0_s, dwell_s, next_dwell_s, duration_s: float):
    """Whether a pair started now would end past the budget ``duration_s`` from ``t0_s``, judged
    by the length of the pair just done (from ``last_pair_end_s`` to ``now_s``) with its dwells of
    ``dwell_s`` changed to the next pair's ``next_dwell_s`` (a seek's start); floats, or arrays
    over a batch of runs."""
    span = now_s - last_pair_end_s + 2.0 * (next_dwell_s - dwell_s)
    return now_s - t0_s + span > duration_s + 1e-6


class Experiment(ABC, Generic[C, S]):
    """Base of the experiments (see the module notes).

    Parameters
    ----------
    config : ExperimentConfig
        The experiment's own configuration class.
    """

    name: ClassVar[str] = ""
    config_type: ClassVar[type[ExperimentConfig]] = ExperimentConfig
    #: Default time budget, s.
    default_duration_s: ClassVar[float] = 8 * SECONDS_PER_HOUR
    #: What the result estimates (None: nothing to score, e.g. a static recording).
    quantity: ClassVar[Quantity | None] = None
    #: The configuration takes the stage zero's known heading (``known_heading_deg``): real
    #: hardware must be told it, a simulation gives its truth.
    needs_known_heading: ClassVar[bool] = False
    #: The truth of a simulated run is given as the stage zero's offset from east (the seek
    #: starts believing it points east); other experiments take a true heading.
    truth_from_east: ClassVar[bool] = False
    #: The configuration names its reported estimator (``estimator``), and further ones can be
    #: scored on the same dwells (:meth:`scoring`).
    scores_estimators: ClassVar[bool] = False
    #: Analyses of the recorded samples its sessions get (``allan``; see
    #: :mod:`gyrocompass.analysis.session_analyses`).
    session_analyses: ClassVar[tuple[str, ...]] = ()
    #: The schedule :func:`~gyrocompass.core.estimation.prediction.predict_accuracy` models for
    #: it (None: no prediction).
    prediction_schedule: ClassVar[str | None] = None
    #: The schedule ``gyrocompass plan`` searches for it
    #: (:data:`~gyrocompass.core.estimation.planning.PLAN_SCHEDULES`; None: not planned).
    plan_schedule: ClassVar[str | None] = None

    def __init__(self, config: C) -> None:
        if not isinstance(config, self.config_type):
            raise TypeError(f"{self.name} needs a {self.config_type.__name__}, got {type(config).__name__}")
        self.config: C = config

    # ---------------------------------------------------------------- state
    @abstractmethod
    def initial_state(self, t0_s: float) -> S:
        """The state before the first step, the clock at ``t0_s``."""

    @abstractmethod
    def state_to_dict(self, state: S) -> dict[str, Any]:
        """The state as plain JSON values (for checkpoints)."""

    @abstractmethod
    def state_from_dict(self, d: dict[str, Any]) -> S:
        """The state :meth:`state_to_dict` wrote; ValueError when malformed."""

    # ---------------------------------------------------------------- running
    @abstractmethod
    def step(self, rig: Rig, state: S) -> StepOutput:
        """Measure one dwell on the rig and consume it; updates ``state`` in place."""

    @abstractmethod
    def consume(self, state: S, dwell: Dwell, role: str) -> dict[str, Any] | None:
        """The protocol's estimation: take one prepared dwell in its role; returns what it added
        to the estimate.  Called by :meth:`feed_dwell` only."""

    def feed_dwell(self, state: S, dwell: Dwell, role: str) -> dict[str, Any] | None:
        """Count the dwell's flagged samples, add its accelerometer means to the tilt fit and,
        with ``tilt_compensation``, remove the tilt's share from its mean; then :meth:`consume`
        it (live and in a replay)."""
        if dwell.n_flagged:
            state.flagged_samples += dwell.n_flagged
            state.flagged_dwells += 1
        if dwell.has_accel:
            state.tilt.add(dwell.stage_angle_deg, dwell.accel_x_g, dwell.accel_y_g)
            if self.config.tilt_compensation:
                k = tilt_pickup_deg_s_per_g(self.config.latitude_deg, self.config.sensor.g_sensitivity_deg_s_per_g)
                dwell = dwell.with_rate(dwell.rate_deg_s - k * dwell.accel_x_g)
        return self.consume(state, dwell, role)

    def tilt_summary(self, state: S) -> dict[str, Any] | None:
        """The rotation axis' tilt fitted from the dwells' accelerometer means, the heading error it
        would cause uncompensated, and whether it was compensated; None without three stage angles."""
        try:
            fit = state.tilt.fit()
        except (ValueError, np.linalg.LinAlgError):
            return None
        return {"tilt_deg": fit.tilt_deg, "toward_stage_deg": fit.toward_stage_deg,
                "tilt_two_sigma_deg": 2 * fit.tilt_sd_deg if math.isfinite(fit.tilt_sd_deg) else None,
                "heading_error_bound_deg": heading_error_bound_deg(fit.tilt_deg, self.config.latitude_deg),
                "compensated": self.config.tilt_compensation, "n_dwells": state.tilt.n}

    def finish(self, state: S) -> Finished:
        """How the experiment ended (:class:`Finished`): its typed result, the rotation axis'
        tilt where the dwells carry the accelerometer's means, and the samples flagged."""
        return Finished(self.result(state), self.tilt_summary(state), state.flagged_samples, state.flagged_dwells)

    def done(self, state: S) -> bool:
        """Whether the experiment has finished."""
        return state.done

    def elapsed_s(self, state: S) -> float:
        """Time since the start, s."""
        return state.now_s - state.t0_s

    def measure_dwell(self, rig: Rig, state: S, angle_deg: float, dwell_s: float, role: str, *,
                      ends_pair: bool = True) -> StepOutput:
        """One step of a dwelling protocol: turn to ``angle_deg``, settle, dwell ``dwell_s``, feed
        the dwell in its ``role`` (:meth:`feed_dwell`).  The time budget is checked only where
        ``ends_pair``: a protocol of reversal pairs never stops half way through one, and it never
        starts one that would end past the budget (judged by the length of the pair just done), so
        that a run ends within its ``duration_s`` (after one pair at least)."""
        rec = StepRecorder(last_temperature_c=state.last_temperature_c)
        d = measure_at(rig, rec, angle_deg, dwell_s=dwell_s, settle_s=self.config.settle_s)
        rec.dwells[-1]["role"] = role
        estimate = self.feed_dwell(state, d, role)
        state.last_temperature_c = rec.last_temperature_c
        if ends_pair:
            now = rig.clock.now_s()
            last_end = state.t0_s if state.pair_ended_s is None else state.pair_ended_s
            state.pair_ended_s = now
            self.tick(state, now)
            upcoming = self.upcoming_dwell_s(state)
            if next_pair_overruns(now, last_end, state.t0_s, dwell_s, dwell_s if upcoming is None else upcoming,
                                  self.config.duration_s):
                state.done = True  # the next pair would not end within the budget
        else:
            state.now_s = rig.clock.now_s()
            state.step += 1
        return StepOutput(rec.columns(), rec.moves, rec.dwells, estimate)

    def upcoming_dwell_s(self, state: S) -> float | None:
        """The dwell of the next step, where a protocol changes it as it goes (None: the same as
        the last), for the time budget of :meth:`measure_dwell`."""
        return None

    def tick(self, state: S, now_s: float) -> None:
        """Count a step and end the experiment once the time budget is used."""
        state.now_s = now_s
        state.step += 1
        if self.elapsed_s(state) >= self.config.duration_s - 1e-9:
            state.done = True

    def status(self, state: S) -> str:
        """One short line for a progress display."""
        return ""

    def stage_angle_deg(self, state: S) -> float | None:
        """The stage angle the state's estimate refers to, deg (checked when a real rig resumes)."""
        return None

    @abstractmethod
    def result(self, state: S) -> Any:
        """The typed result (with ``as_dict()``) of the state."""

    # ---------------------------------------------------------------- what the layers above ask
    @classmethod
    def scoring(cls, config: C, estimators: Collection[str]) -> Experiment[C, S]:
        """The experiment a campaign runs, keeping in every step's estimate those of the scored
        ``estimators`` (the others answer at the end)."""
        return cls(config)

    @classmethod
    def replay_config(cls, config: C, estimator: str | None) -> C:
        """The configuration a replay re-estimates with, given another ``estimator`` (None: the
        session's own); ValueError, saying why, where the estimator does not apply."""
        if estimator is not None:
            raise ValueError(f"--estimator {estimator} does not apply to a {cls.name} session (it has none to choose)")
        return config

    def replay_result(self, state: S, result: dict[str, Any], estimator: str | None) -> dict[str, Any]:
        """A replay's result from the state it rebuilt and the result :meth:`finish` gave."""
        return result

    def campaign_series(self, estimates: list[dict[str, Any]], names: list[str]) -> dict[str, list[list[float]]]:
        """Each scored estimator's ``[t_s, value, sd]`` after every step that added an estimate,
        from the steps' estimates (the first name is the live one)."""
        if self.quantity is None or not names:
            return {}
        return {names[0]: self.quantity.series(estimates)}

    def figures(self, estimates: list[dict[str, Any]], result: dict[str, Any],
                reference: float | None) -> list[Figure]:
        """The figures of the experiment's own, from the steps' estimates and the (scored) result;
        ``reference`` is what the quantity is compared with (the simulated truth, the theory),
        None where nothing is known."""
        q = self.quantity
        if q is None:
            return []
        series = q.series(estimates)
        if not series:
            return []
        t, v, sd = (list(c) for c in zip(*series))
        return [Figure("estimate", f"The {q.label} against time with its 2-sigma bounds"
                       + (f" and the {q.reference_label}" if reference is not None else ""),
                       {"t_s": t, "value": v, "sd": sd, "reference": reference, "quantity": q})]
