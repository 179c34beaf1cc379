"""``characterize``: a long static recording for Allan analysis (section 2.1, fig. 1).

The stage turns the sensing axis east-west once (where the stage zero's heading is known, so the
Earth's rate adds nothing) and holds it there while the gyro streams; each step records one block.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from gyrocompass.core.conventions import SECONDS_PER_HOUR, wrap_deg_360
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.devices.interfaces import Rig
from gyrocompass.experiments.base import ConfigError, Experiment, ExperimentConfig, RunState, StepOutput, _finite
from gyrocompass.experiments.measuring import StepRecorder, dwell, settle, turn_to


@dataclass(frozen=True, kw_only=True)
class CharacterizeConfig(ExperimentConfig):
    """The static recording.

    Attributes
    ----------
    known_heading_deg : float or None
        The stage zero's heading, deg, to hold the axis east-west; None holds it at the stage zero.
    block_s : float
        Recorded per step, s (> 0).
    """

    experiment = "characterize"
    #: a static recording has no dwells nor moves to settle after
    unused = ("dwell_s", "settle_s")
    #: the fewest samples an Allan analysis of the record is worth
    min_samples: ClassVar[int] = 1000

    known_heading_deg: float | None = None
    block_s: float = 600.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.known_heading_deg is not None:
            _finite("known_heading_deg", self.known_heading_deg, unit="deg")
        _finite("block_s", self.block_s, low=0.0, low_open=True, unit="s")
        samples = self.duration_s * self.sensor.sample_rate_hz
        if samples < self.min_samples:
            raise ConfigError("duration_s", self.duration_s,
                              f"records {samples:.0f} samples at {self.sensor.sample_rate_hz:g} Hz; an Allan analysis "
                              f"needs at least {self.min_samples}: give {self.min_samples / self.sensor.sample_rate_hz:g} s "
                              "or more (hours to see the bias instability)")


@dataclass
class CharacterizeState(RunState):
    """The samples so far."""

    n_samples: int = 0


@dataclass(frozen=True)
class CharacterizeResult:
    """What was recorded (the Allan analysis reads the session's samples)."""

    n_samples: int
    stage_angle_deg: float
    elapsed_s: float
    protocol: str = "characterize"

    def as_dict(self) -> dict[str, Any]:
        """The result's JSON object."""
        return dict(self.__dict__)


class Characterize(Experiment[CharacterizeConfig, CharacterizeState]):
    """A long static recording, the axis east-west when the stage zero's heading is known."""

    name = "characterize"
    config_type = CharacterizeConfig
    default_duration_s = 2 * SECONDS_PER_HOUR
    needs_known_heading = True
    #: its result is the Allan analysis of what it recorded
    session_analyses = ("allan",)

    @property
    def angle_deg(self) -> float:
        """The stage angle the recording is made at."""
        known = self.config.known_heading_deg
        return float(wrap_deg_360(90.0 - known)) if known is not None else 0.0

    def initial_state(self, t0_s: float) -> CharacterizeState:
        """Nothing recorded yet."""
        return CharacterizeState(t0_s=t0_s, now_s=t0_s)

    def state_to_dict(self, state: CharacterizeState) -> dict[str, Any]:
        """Plain values."""
        return {**state.run_dict(), "n_samples": state.n_samples}

    def state_from_dict(self, d: dict[str, Any]) -> CharacterizeState:
        """Read back, checked."""
        st = CharacterizeState(**RunState.run_fields(d))
        n = d.get("n_samples")
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"malformed characterize state (n_samples={n!r})")
        st.n_samples = n
        return st

    def step(self, rig: Rig, state: CharacterizeState) -> StepOutput:
        """Turn and settle once, then record one block."""
        c = self.config
        rec = StepRecorder(last_temperature_c=state.last_temperature_c)
        if state.step == 0:
            turn_to(rig, rec, self.angle_deg)
            settle(rig, rec, c.settle_s)
        left = c.duration_s - self.elapsed_s(state)
        d = dwell(rig, rec, min(c.block_s, max(left, 1e-3)))
        rec.dwells[-1]["role"] = "static"
        self.feed_dwell(state, d, "static")
        state.last_temperature_c = rec.last_temperature_c
        self.tick(state, rig.clock.now_s())
        return StepOutput(rec.columns(), rec.moves, rec.dwells, None)

    def consume(self, state: CharacterizeState, dwell: Dwell, role: str) -> None:
        """Count the block's samples."""
        state.n_samples += dwell.n + dwell.n_flagged

    def status(self, state: CharacterizeState) -> str:
        """Samples so far."""
        return f"{state.n_samples} samples"

    def result(self, state: CharacterizeState) -> CharacterizeResult:
        """Samples recorded and the stage angle."""
        return CharacterizeResult(state.n_samples, self.angle_deg, self.elapsed_s(state))
