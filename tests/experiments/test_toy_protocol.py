"""A new protocol is one file: a toy experiment, written here and registered with one call, runs
through ``run``, ``replay``, ``report`` and ``montecarlo`` with no other file knowing it.

The toy measures the observable Earth rate with reversal pairs along the meridian: with the
stage zero's heading known it dwells with the sensing axis north, then south; eq. (2) gives
``+A + b`` and ``-A + b``, so half their difference is ``A = Omega_e cos(lat)`` (eq. 3) whatever
the bias.  Its 2-sigma is the spread of the pairs' halves, so the check against the WGS84 value
below is not the toy's own formula re-typed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import pytest

from gyrocompass.cli.main import main
from gyrocompass.core.conventions import wrap_deg_360
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.experiments import registry
from gyrocompass.experiments.base import EARTH_RATE, ConfigError, Experiment, ExperimentConfig, RunState, StepOutput
from gyrocompass.experiments.measuring import StepRecorder, measure_at

# WGS84 Earth rate, written here from the constant, not taken from the package
OMEGA_E_DEG_S = math.degrees(7.292115e-5)


@dataclass(frozen=True, kw_only=True)
class MeridianConfig(ExperimentConfig):
    """The toy's configuration: the stage zero's known heading, deg."""

    min_dwells = 2
    experiment = "meridian"
    known_heading_deg: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.known_heading_deg is None or not math.isfinite(self.known_heading_deg):
            raise ConfigError("known_heading_deg", self.known_heading_deg, "must be given (deg)")


@dataclass
class MeridianState(RunState):
    plus_deg_s: float | None = None
    halves: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class MeridianResult:
    pairs: int
    elapsed_s: float
    earth_rate_deg_s: float
    earth_rate_two_sigma_deg_s: float
    theoretical_earth_rate_deg_s: float

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class Meridian(Experiment[MeridianConfig, MeridianState]):
    """North, south, north, south: the Earth rate from reversal pairs on the meridian."""

    name = "meridian"
    config_type = MeridianConfig
    default_duration_s = 3600.0
    quantity = EARTH_RATE
    needs_known_heading = True

    def _angle_deg(self, south: bool) -> float:
        # the stage angle that puts the sensing axis at heading 0 (north) or 180 (south)
        assert self.config.known_heading_deg is not None
        return float(wrap_deg_360((180.0 if south else 0.0) - self.config.known_heading_deg))

    def initial_state(self, t0_s: float) -> MeridianState:
        return MeridianState(t0_s=t0_s, now_s=t0_s)

    def state_to_dict(self, state: MeridianState) -> dict[str, Any]:
        return {**state.run_dict(), "plus_deg_s": state.plus_deg_s, "halves": state.halves}

    def state_from_dict(self, d: dict[str, Any]) -> MeridianState:
        return MeridianState(**RunState.run_fields(d), plus_deg_s=d["plus_deg_s"], halves=list(d["halves"]))

    def step(self, rig, state: MeridianState) -> StepOutput:
        c = self.config
        south = state.plus_deg_s is not None
        rec = StepRecorder(last_temperature_c=state.last_temperature_c)
        d = measure_at(rig, rec, self._angle_deg(south), dwell_s=c.dwell_s, settle_s=c.settle_s)
        role = "south" if south else "north"
        rec.dwells[-1]["role"] = role
        estimate = self.feed_dwell(state, d, role)
        state.last_temperature_c = rec.last_temperature_c
        self.tick(state, rig.clock.now_s())
        return StepOutput(rec.columns(), rec.moves, rec.dwells, estimate)

    def consume(self, state: MeridianState, dwell: Dwell, role: str) -> dict[str, Any] | None:
        if role == "north":
            state.plus_deg_s = dwell.rate_deg_s
            return None
        assert state.plus_deg_s is not None
        state.halves.append(0.5 * (state.plus_deg_s - dwell.rate_deg_s))
        state.plus_deg_s = None
        mean, sd = self._mean_sd(state)
        return {"t_s": dwell.t_end_s - state.t0_s, "earth_rate_deg_s": mean, "earth_rate_sd_deg_s": sd}

    @staticmethod
    def _mean_sd(state: MeridianState) -> tuple[float, float]:
        n = len(state.halves)
        mean = sum(state.halves) / n
        if n < 2:
            return mean, math.inf
        var = sum((h - mean) ** 2 for h in state.halves) / (n - 1)
        return mean, math.sqrt(var / n)

    def result(self, state: MeridianState) -> MeridianResult:
        mean, sd = self._mean_sd(state) if state.halves else (math.nan, math.nan)
        theo = OMEGA_E_DEG_S * math.cos(math.radians(self.config.latitude_deg))
        return MeridianResult(len(state.halves), self.elapsed_s(state), mean, 2 * sd, theo)


@pytest.fixture
def meridian():
    before = dict(registry.EXPERIMENTS)
    registry.register_experiment(Meridian)  # the one line a new protocol adds
    yield
    registry.EXPERIMENTS.clear()
    registry.EXPERIMENTS.update(before)


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_toy_protocol_runs_through_run_replay_report_and_montecarlo(meridian, tmp_path, capsys):
    session = tmp_path / "m"
    run = _json(capsys, ["run", "meridian", "--rate", "20", "--duration", "2h", "--dwell", "2min", "--settle", "5s",
                         "--true-heading", "37", "--seed", "5", "--session", str(session), "--json"])
    assert run["status"] == "completed"
    assert run["pairs"] >= 20
    # the Earth rate at the default latitude (61.449 deg), from WGS84, within 4 of the toy's own sigmas
    theo = OMEGA_E_DEG_S * math.cos(math.radians(61.449))
    assert run["theoretical_earth_rate_deg_s"] == pytest.approx(theo, rel=1e-9)
    assert abs(run["earth_rate_deg_s"] - theo) < 2 * run["earth_rate_two_sigma_deg_s"]

    # replay re-runs the toy's own estimation on the recorded samples: the live result exactly
    replayed = _json(capsys, ["replay", str(session), "--json"])
    assert replayed["earth_rate_deg_s"] == pytest.approx(run["earth_rate_deg_s"], rel=1e-12)
    assert replayed["complete"] is True
    # an estimator does not apply: the class said so (the base's rule), one line, exit 2
    assert main(["replay", str(session), "--estimator", "gls"]) == 2
    assert "does not apply to a meridian session" in capsys.readouterr().err

    # the report draws the toy's figure from its quantity, and says how it was run
    out = tmp_path / "m.html"
    assert main(["report", str(session), "--out", str(out)]) == 0
    page = out.read_text()
    assert "observable Earth rate against time" in page and "meridian" in page
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["protocol"] == "meridian" and summary["status"] == "completed"

    # a campaign scores it against its reference, in its unit
    camp = tmp_path / "camp"
    mc = _json(capsys, ["montecarlo", "--protocol", "meridian", "--runs", "6", "--workers", "1", "--chunk", "3",
                        "--duration", "1h", "--dwell", "2min", "--out", str(camp), "--json"])
    assert mc["runs"] == 6
    entry = mc["estimators"]["meridian"]
    assert entry["runs_with_estimate"] == 6
    assert 0 < entry["final_abs_error_p95_deg_s"] < 0.5 * theo
    assert "final_two_sigma_median_deg_s" in entry and "time_to_p95_below_threshold_s" not in entry
    # flags of other protocols are refused by the toy's configuration and class
    assert main(["montecarlo", "--protocol", "meridian", "--runs", "2", "--estimator", "gls",
                 "--out", str(tmp_path / "x")]) == 2
    assert "--estimator does not apply to meridian" in capsys.readouterr().err
    assert main(["run", "meridian", "--initial-offset", "10", "--session", str(tmp_path / "y")]) == 2
    assert "--initial-offset does not apply to meridian" in capsys.readouterr().err
