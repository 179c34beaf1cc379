"""``sweep`` (fig. 6 of Iozan et al. 2012): omega+ and omega- at stage positions a fixed step apart.

At every position the gyro is averaged, then turned 180 deg and averaged again; the differenced
rates (eq. 3) against the stage angle trace ``A cos(psi0 + theta)``, and the sine fit of section
2.3 gives the heading of the stage zero and the observable Earth rate ``A`` (no prior, no
quadrant ambiguity).  The same pair measurement gives the seek its sweep prior
(:mod:`.seek`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG, two_sigma_deg, wrap_deg_180, wrap_deg_360
from gyrocompass.core.physics.earth import horizontal_earth_rate_rad_s
from gyrocompass.core.estimation.measurements import DifferencedRate, Dwell, difference_pair
from gyrocompass.core.estimation.noise_model import paper_ekf_tuning
from gyrocompass.core.estimation.quadrant import SineFit, fit_sine
from gyrocompass.core.estimation.estimator_registry import make_estimator
from gyrocompass.devices.interfaces import Rig
from gyrocompass.experiments.base import (HEADING, ConfigError, Experiment, ExperimentConfig, Figure, RunState, SparseResult,
                                          StepOutput, _finite)
from gyrocompass.experiments.measuring import StepRecorder, measure_at


def sweep_positions(step_deg: float, span_deg: float, *, include_end: bool) -> list[float]:
    """Stage positions from 0 in ``step_deg`` steps over ``span_deg`` (the end included or not)."""
    end = span_deg + 1e-9 if include_end else span_deg - 1e-9
    return [float(p) for p in np.arange(0.0, end, step_deg)]


@dataclass
class PairSweep:
    """Progress through a sweep of reversal pairs: the position, the omega+ dwell in hand, and the
    differenced pairs so far (stage angle deg, time s, delta omega rad/s, delta T degC)."""

    positions: list[float]
    wrap_minus: bool
    i: int = 0
    plus: Dwell | None = None
    pairs: list[list[float]] = field(default_factory=list)

    @property
    def finished(self) -> bool:
        """Every position measured."""
        return self.i >= len(self.positions)

    def next_angle_deg(self) -> float:
        """Where the next dwell is: the position, or 180 deg past it for omega-."""
        p = self.positions[self.i]
        if self.plus is None:
            return p
        return float(wrap_deg_360(p + 180.0)) if self.wrap_minus else p + 180.0

    def next_role(self) -> str:
        """``plus`` or ``minus``."""
        return "plus" if self.plus is None else "minus"

    def consume(self, dwell: Dwell, t0_s: float) -> DifferencedRate | None:
        """Take the next dwell; returns the pair (eq. 3) when it completes one."""
        if self.plus is None:
            self.plus = dwell
            return None
        pair = difference_pair(self.plus, dwell)
        self.pairs.append([self.positions[self.i], pair.t_s - t0_s, pair.delta_omega_rad_s, pair.delta_temp_c])
        self.plus = None
        self.i += 1
        return pair

    def fit(self) -> SineFit:
        """The sine fit (no offset: eq. 3 cancelled the bias) of the pairs so far; ValueError
        with fewer than two distinct positions."""
        return fit_sine(np.array([q[0] for q in self.pairs]) * RAD_PER_DEG, np.array([q[2] for q in self.pairs]),
                        offset=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain values."""
        return {"i": self.i, "plus": None if self.plus is None else self.plus.as_dict(), "pairs": self.pairs}

    def load(self, d: dict[str, Any]) -> None:
        """Read back :meth:`to_dict`; ValueError when malformed."""
        try:
            i = d["i"]
            plus = None if d["plus"] is None else Dwell.from_dict(d["plus"])
            pairs = [[float(v) for v in q] for q in d["pairs"]]
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed sweep state ({exc})") from None
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i <= len(self.positions) or any(len(q) != 4 for q in pairs):
            raise ValueError("malformed sweep state")
        self.i, self.plus, self.pairs = i, plus, pairs


@dataclass(frozen=True, kw_only=True)
class SweepConfig(ExperimentConfig):
    """The sweep of fig. 6.

    Attributes
    ----------
    step_deg : float
        Between positions, deg (> 0).
    span_deg : float
        From the first position to the last, deg (the paper: 450).
    """

    min_dwells = 6  # three positions: a sine of unknown amplitude, phase and offset
    experiment = "sweep"

    step_deg: float = 10.0
    span_deg: float = 450.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _finite("step_deg", self.step_deg, low=0.0, low_open=True, unit="deg")
        _finite("span_deg", self.span_deg, low=0.0, unit="deg")
        n = len(sweep_positions(self.step_deg, self.span_deg, include_end=True))
        if n < 3:
            raise ConfigError("span_deg", self.span_deg,
                              f"gives {n} position{'s' if n != 1 else ''} {self.step_deg:g} deg apart: the sine fit "
                              f"(offset, amplitude, phase) needs at least three, a span of {2 * self.step_deg:g} deg or more")
        per_position_s = 2 * (self.dwell_s + self.settle_s)  # the moves come on top
        fits = int(self.duration_s // per_position_s)
        if fits < n:
            covered = max(0, fits - 1) * self.step_deg
            raise ConfigError("duration_s", self.duration_s,
                              f"holds at most {fits} of the sweep's {n} positions ({covered:g} of its {self.span_deg:g} deg, "
                              f"each two dwells and two settlings): give at least {n * per_position_s / 3600:.3g} h "
                              "plus the moves, or a shorter --dwell")


@dataclass
class SweepState(RunState):
    """Where the sweep stands."""

    sweep: PairSweep | None = None


@dataclass(frozen=True)
class SweepResult(SparseResult):
    """Heading of the stage zero and observable Earth rate from the sine fit of fig. 6."""

    pairs: int
    elapsed_s: float
    heading_deg: float | None = None
    heading_two_sigma_deg: float | None = None
    earth_rate_deg_s: float | None = None
    earth_rate_two_sigma_deg_s: float | None = None
    theoretical_earth_rate_deg_s: float | None = None
    residual_sd_deg_s: float | None = None
    estimator: str | None = None
    note: str | None = None
    protocol: str = "sweep"


def sweep_estimate(fit: SineFit, latitude_deg: float) -> dict[str, Any]:
    """The sweep's figures from its sine fit (fig. 6)."""
    theo = float(horizontal_earth_rate_rad_s(latitude_deg * RAD_PER_DEG)) * DEG_PER_RAD
    return {"heading_deg": float(wrap_deg_180(fit.psi0_rad * DEG_PER_RAD)),
            "heading_two_sigma_deg": two_sigma_deg(fit.psi0_var_rad2),
            "earth_rate_deg_s": fit.amplitude_rad_s * DEG_PER_RAD,
            "earth_rate_two_sigma_deg_s": 2 * fit.amplitude_sd_rad_s * DEG_PER_RAD,
            "theoretical_earth_rate_deg_s": theo, "residual_sd_deg_s": fit.residual_sd_rad_s * DEG_PER_RAD, "estimator": "sine-fit"}


class Sweep(Experiment[SweepConfig, SweepState]):
    """Fig. 6: ``span`` degrees in ``step`` degree steps, omega+ and omega- at every position."""

    name = "sweep"
    config_type = SweepConfig
    quantity = HEADING
    prediction_schedule = "sweep"

    @classmethod
    def replay_config(cls, config: SweepConfig, estimator: str | None) -> SweepConfig:
        """The sine fit (its own), or a heading estimator of the registry over the same pairs; not
        the paper EKF, which needs the loop's turns toward east."""
        if estimator == "paper-ekf":
            raise ValueError("the estimator 'paper-ekf' does not apply to a sweep session: use sine-fit or batch-gn")
        return config

    def replay_result(self, state: SweepState, result: dict[str, Any], estimator: str | None) -> dict[str, Any]:
        """The sine fit's result, its heading re-estimated by ``estimator`` where one is given."""
        if estimator in (None, "sine-fit") or "heading_deg" not in result:
            return result
        assert state.sweep is not None
        cfg = self.config
        tuning = paper_ekf_tuning(cfg.noise_model, latitude_rad=cfg.latitude_deg * RAD_PER_DEG, dwell_s=cfg.dwell_s,
                                  stage_position_sd_deg=cfg.stage_position_sd_deg)
        est = make_estimator(estimator, tuning)
        est.start(0.0, math.pi**2, 0.0)
        for position_deg, t_s, dw, dT in state.sweep.pairs:
            est.update(DifferencedRate(t_s, position_deg * RAD_PER_DEG, dw, dT, 0, 0, 0))
        report = est.estimate()
        if report is None:
            raise ValueError(f"{estimator} finds no heading in the sweep's pairs")
        return {**result, "heading_deg": report.heading_deg, "heading_two_sigma_deg": report.two_sigma_deg,
                "estimator": estimator}

    def figures(self, estimates: list[dict[str, Any]], result: dict[str, Any], reference: float | None) -> list[Figure]:
        """Fig. 6: the differenced rates against stage angle with the fitted sine."""
        pairs = [e for e in estimates if "position_deg" in e]
        if not pairs or not isinstance(result.get("heading_deg"), (int, float)):
            return []
        return [Figure("sine", "Differenced rates against stage angle with the fitted sine (fig. 6)",
                       {"positions_deg": [e["position_deg"] for e in pairs],
                        "delta_deg_s": [e["delta_omega_deg_s"] for e in pairs],
                        "heading_deg": result["heading_deg"], "amplitude_deg_s": result["earth_rate_deg_s"]})]

    def _plan(self) -> PairSweep:
        # the positions run on past 360 deg, as the paper's 450 deg rotation does
        return PairSweep(sweep_positions(self.config.step_deg, self.config.span_deg, include_end=True), wrap_minus=False)

    def initial_state(self, t0_s: float) -> SweepState:
        """At the first position."""
        return SweepState(t0_s=t0_s, now_s=t0_s, sweep=self._plan())

    def state_to_dict(self, state: SweepState) -> dict[str, Any]:
        """Plain values."""
        assert state.sweep is not None
        return {**state.run_dict(), "sweep": state.sweep.to_dict()}

    def state_from_dict(self, d: dict[str, Any]) -> SweepState:
        """Read back, checked."""
        st = SweepState(**RunState.run_fields(d), sweep=self._plan())
        assert st.sweep is not None
        st.sweep.load(d.get("sweep") or {})
        return st

    def step(self, rig: Rig, state: SweepState) -> StepOutput:
        """One dwell: omega+ at the position or omega- 180 deg past it."""
        assert state.sweep is not None
        c = self.config
        rec = StepRecorder(last_temperature_c=state.last_temperature_c)
        role = state.sweep.next_role()
        d = measure_at(rig, rec, state.sweep.next_angle_deg(), dwell_s=c.dwell_s, settle_s=c.settle_s)
        rec.dwells[-1].update(role=role, position_deg=state.sweep.positions[state.sweep.i])
        estimate = self.feed_dwell(state, d, role)
        state.last_temperature_c = rec.last_temperature_c
        self.tick(state, rig.clock.now_s())
        if state.sweep.finished:
            state.done = True
        return StepOutput(rec.columns(), rec.moves, rec.dwells, estimate)

    def consume(self, state: SweepState, dwell: Dwell, role: str) -> dict[str, Any] | None:
        """Pair the dwell; a completed pair is the step's addition."""
        assert state.sweep is not None
        pair = state.sweep.consume(dwell, state.t0_s)
        if pair is None:
            return None
        return {"t_s": pair.t_s - state.t0_s, "position_deg": state.sweep.pairs[-1][0],
                "delta_omega_deg_s": pair.delta_omega_rad_s * DEG_PER_RAD, "delta_temp_c": pair.delta_temp_c}

    def status(self, state: SweepState) -> str:
        """The position reached."""
        assert state.sweep is not None
        return f"position {state.sweep.i}/{len(state.sweep.positions)}"

    def result(self, state: SweepState) -> SweepResult:
        """The sine fit of every pair, or a note with too few positions."""
        assert state.sweep is not None
        n = len(state.sweep.pairs)
        if 2 * n < SweepConfig.min_dwells:
            return SweepResult(n, self.elapsed_s(state), note=f"fewer than {SweepConfig.min_dwells // 2} positions: no sine fit")
        span = state.sweep.pairs[-1][0] - state.sweep.pairs[0][0]
        note = None
        if span < 360.0 - 1e-9:
            note = (f"the sweep covered {span:g} of its {self.config.span_deg:g} deg: a sine fit over less than a turn "
                    "leans on too few positions, and its heading is weak")
        return SweepResult(n, self.elapsed_s(state), note=note,
                           **sweep_estimate(state.sweep.fit(), self.config.latitude_deg))
