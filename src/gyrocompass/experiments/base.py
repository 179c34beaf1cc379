"""What every experiment is: a typed configuration, a typed state, and a step.

An experiment is written once against a :class:`~gyrocompass.devices.interfaces.Rig` and never
asks what kind of rig it has.  Each :meth:`Experiment.step` measures one dwell (or one block of
a static recording) and hands it to :meth:`Experiment.consume`, the experiment's estimation; a
replay feeds the recorded dwells to the same :meth:`~Experiment.consume`, so it reproduces the
live estimate by construction.  The state holds what a resume needs (filter states, the stage
angle the heading refers to, the pair in progress), never the history: what each step added
goes into its record (:attr:`StepOutput.estimate`).  Experiments never print, never write
files, and know no command-line flag.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from gyrocompass.core.conventions import SECONDS_PER_HOUR
from gyrocompass.core.earth import check_latitude_deg
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.core.estimation.noise_model import NoiseModel
from gyrocompass.core.gyro_model import GyroSpec
from gyrocompass.core.tilt import TiltSums, heading_error_bound_deg, tilt_pickup_deg_s_per_g
from gyrocompass.devices.interfaces import Rig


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
        mean: :func:`~gyrocompass.core.tilt.tilt_pickup_deg_s_per_g`) before the estimation; it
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

    def run_dict(self) -> dict[str, Any]:
        """These fields as plain values."""
        return {"t0_s": self.t0_s, "now_s": self.now_s, "step": self.step, "done": self.done,
                "last_temperature_c": self.last_temperature_c, "flagged_samples": self.flagged_samples,
                "flagged_dwells": self.flagged_dwells, "tilt": self.tilt.to_list()}

    @staticmethod
    def run_fields(d: dict[str, Any]) -> dict[str, Any]:
        """These fields read back from :meth:`run_dict`; ValueError when malformed."""
        try:
            out = {"t0_s": float(d["t0_s"]), "now_s": float(d["now_s"]), "step": d["step"], "done": d["done"],
                   "last_temperature_c": float(d["last_temperature_c"]), "flagged_samples": d["flagged_samples"],
                   "flagged_dwells": d["flagged_dwells"]}
            # a state written before the accelerometer was recorded has no tilt sums
            out["tilt"] = TiltSums.from_list(d["tilt"]) if "tilt" in d else TiltSums()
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
        return out


@dataclass
class StepOutput:
    """What one step measured and added.

    Attributes
    ----------
    samples : dict of str to ndarray
        The step's rows (:data:`~gyrocompass.core.samples.STEP_COLUMNS`).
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


C = TypeVar("C", bound=ExperimentConfig)
S = TypeVar("S", bound=RunState)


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
        """The estimation: take one dwell in its role; returns what it added to the estimate."""

    def take(self, state: S, dwell: Dwell, role: str) -> dict[str, Any] | None:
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

    def finish(self, state: S) -> tuple[Any, dict[str, Any]]:
        """The typed result and its JSON object, which also says how many samples were flagged
        (saturated or faulty, left out of the means) and warns in one line when any were, and
        gives the rotation axis' tilt where the dwells carry the accelerometer's means."""
        typed = self.result(state)
        out = typed.as_dict()
        tilt = self.tilt_summary(state)
        if tilt is not None:
            out["tilt"] = tilt
        if state.flagged_samples:
            out["flagged_samples"] = state.flagged_samples
            out["flagged_dwells"] = state.flagged_dwells
            note = (f"{state.flagged_samples} samples in {state.flagged_dwells} dwells were flagged (saturated or "
                    "faulty) and left out of the means: check the sensor's range and its connection")
            out["warning"] = f"{out['warning']}; {note}" if out.get("warning") else note
        return typed, out

    def done(self, state: S) -> bool:
        """Whether the experiment has finished."""
        return state.done

    def elapsed_s(self, state: S) -> float:
        """Time since the start, s."""
        return state.now_s - state.t0_s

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
