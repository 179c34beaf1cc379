"""``indexing``: the heading from N stage positions spread evenly round the circle (beyond the paper).

The stage visits the angles ``j 360 / N`` (``positions`` N = 4, 8 or 16) as reversal pairs,
``theta_j`` then ``theta_j + 180 deg``, for ``j`` = 0 .. N/2 - 1, and starts over; every pair
feeds ``best`` (generalised least squares over every dwell under the sensor's noise model, with
outlier screening: :mod:`~gyrocompass.core.estimation.gls`).  Nothing steers: the schedule is the
same whatever the estimate, so no early estimate can lead it astray, and the positions settle the
quadrant by themselves from the second pair on.

What it costs against the seek: the seek holds the axis near east, where ``d mu / d psi`` is
largest, and indexing spends its time all round, where on average ``sin^2 = 1/2``: under white
noise it needs about twice the seek's time to the same 2-sigma (a 2-sigma ``sqrt 2`` larger for
the same time).  Where flicker or a wrong quadrant hurt the seek's steering more, or where
turning to an estimated angle is not possible (a stage with detents), it is the method to use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from gyrocompass.core.conventions import RAD_PER_DEG
from gyrocompass.core.estimation.estimator_registry import make_estimator
from gyrocompass.core.estimation.gls import heading_fields
from gyrocompass.core.estimation.heading import HeadingEstimator
from gyrocompass.core.estimation.measurements import Dwell, difference_pair
from gyrocompass.core.estimation.noise_model import paper_ekf_tuning
from gyrocompass.devices.interfaces import Rig
from gyrocompass.experiments.base import (HEADING, BestFitResult, ConfigError, Experiment, ExperimentConfig, RunState,
                                          StepOutput)

#: The numbers of positions it takes.
POSITIONS = (4, 8, 16)
#: The estimator every pair feeds.
ESTIMATOR = "best"


@dataclass(frozen=True, kw_only=True)
class IndexingConfig(ExperimentConfig):
    """The indexing's configuration: the number of positions round the circle."""

    min_dwells = 4
    experiment = "indexing"
    positions: int = 4

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.positions, bool) or self.positions not in POSITIONS:
            raise ConfigError("positions", self.positions, f"must be one of {', '.join(map(str, POSITIONS))}")


@dataclass
class IndexingState(RunState):
    """The dwells so far: the pending first dwell of a pair, the pairs, the estimator (None before
    the first pair)."""

    plus: Dwell | None = None
    pairs: int = 0
    estimator: HeadingEstimator | None = None


@dataclass(frozen=True)
class IndexingResult(BestFitResult):
    """The heading of the stage zero with its 2-sigma, and what the fit left out."""

    pairs: int
    elapsed_s: float
    positions: int
    protocol: str = "indexing"


class Indexing(Experiment[IndexingConfig, IndexingState]):
    """N positions evenly round the circle in reversal pairs (see the module notes)."""

    name = "indexing"
    config_type = IndexingConfig
    default_duration_s = 8 * 3600.0
    quantity = HEADING
    plan_schedule = "spread-pairs"

    def __init__(self, config: IndexingConfig) -> None:
        super().__init__(config)
        c = config
        self.tuning = paper_ekf_tuning(c.noise_model, latitude_rad=c.latitude_deg * RAD_PER_DEG, dwell_s=c.dwell_s,
                                       stage_position_sd_deg=c.stage_position_sd_deg)

    def _new_estimator(self) -> HeadingEstimator:
        return make_estimator(ESTIMATOR, self.tuning, model=self.config.noise_model,
                              stage_position_sd_deg=self.config.stage_position_sd_deg)

    def angle_deg(self, dwell_index: int) -> float:
        """The stage angle of a dwell: pair ``k`` at ``theta_(k mod N/2)``, its second half 180 deg on."""
        half = self.config.positions // 2
        pair, second = divmod(dwell_index, 2)
        return (pair % half) * 360.0 / self.config.positions + (180.0 if second else 0.0)

    # ---------------------------------------------------------------- state
    def initial_state(self, t0_s: float) -> IndexingState:
        """Before the first dwell."""
        return IndexingState(t0_s=t0_s, now_s=t0_s)

    def state_to_dict(self, state: IndexingState) -> dict[str, Any]:
        """Plain values."""
        return {**state.run_dict(), "plus": None if state.plus is None else state.plus.as_dict(), "pairs": state.pairs,
                "estimator_state": None if state.estimator is None else state.estimator.state_dict()}

    def state_from_dict(self, d: dict[str, Any]) -> IndexingState:
        """Read back, checked."""
        st = IndexingState(**RunState.run_fields(d))
        try:
            st.plus = None if d["plus"] is None else Dwell.from_dict(d["plus"])
            st.pairs = int(d["pairs"])
            saved = d["estimator_state"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"indexing: malformed state ({exc})") from None
        if saved is not None:
            st.estimator = self._new_estimator()
            st.estimator.load_state_dict(saved)  # it checks its own
        return st

    # ---------------------------------------------------------------- running
    def step(self, rig: Rig, state: IndexingState) -> StepOutput:
        """One dwell at the next position."""
        role = "minus" if state.plus is not None else "plus"
        angle = self.angle_deg(2 * state.pairs + (1 if role == "minus" else 0))
        return self.measure_dwell(rig, state, angle, self.config.dwell_s, role, ends_pair=role == "minus")

    def consume(self, state: IndexingState, dwell: Dwell, role: str) -> dict[str, Any] | None:
        """The first dwell of a pair waits; the second completes it and updates the fit."""
        if role == "plus":
            state.plus = dwell
            return None
        if role != "minus" or state.plus is None:
            raise ValueError(f"indexing: a {role!r} dwell cannot follow {'a plus' if state.plus else 'nothing'}")
        if state.estimator is None:
            state.estimator = self._new_estimator()
            state.estimator.start(0.0, math.pi**2, 0.0)
        est = state.estimator
        est.predict(math.pi)
        est.update(difference_pair(state.plus, dwell))
        state.plus, state.pairs = None, state.pairs + 1
        report = est.estimate()
        if report is None:
            return None
        return {"t_s": dwell.t_end_s - state.t0_s, "heading_deg": report.heading_deg,
                "heading_sd_deg": report.two_sigma_deg / 2.0}

    def result(self, state: IndexingState) -> IndexingResult:
        """The heading after every pair."""
        pairs, elapsed, positions = state.pairs, self.elapsed_s(state), self.config.positions
        est = state.estimator
        if est is None:
            return IndexingResult(pairs, elapsed, positions, note="no reversal pair completed")
        return indexing_result(pairs, elapsed, positions, heading_fields(est, state.t0_s))


def indexing_result(pairs: int, elapsed_s: float, positions: int, fields: dict[str, Any] | None) -> IndexingResult:
    """The result of an indexing run whose fit gave ``fields``
    (:func:`~gyrocompass.core.estimation.gls.heading_fields`; None: no heading yet)."""
    if fields is None:
        return IndexingResult(pairs, elapsed_s, positions,
                              note="no heading yet: the fit needs pairs at two positions a quarter turn apart")
    return IndexingResult(pairs, elapsed_s, positions, **fields)
