"""Adding an estimator is one class and one registry line: a toy estimator runs through
``run seek`` and ``replay`` without touching any other module."""

import json
import math

import pytest

from gyrocompass.cli.main import main
from gyrocompass.core.estimation.heading import HeadingEstimator, HeadingReport
from gyrocompass.core.estimation.estimator_registry import ESTIMATORS, register_estimator


class PriorOnly(HeadingEstimator):
    """A toy: it keeps its prior and counts the pairs it was given."""

    name = "toy-prior"

    def start(self, heading_of_zero_rad, var_rad2, stage_angle_rad):
        self.heading, self.var, self.pairs = heading_of_zero_rad, var_rad2, 0

    def predict(self, rotation_rad):
        pass

    def update(self, pair):
        self.pairs += 1

    def estimate(self):
        return HeadingReport(self.heading, self.var)

    def state_dict(self):
        return {"heading": self.heading, "var": self.var, "pairs": self.pairs}

    def load_state_dict(self, state):
        self.heading, self.var, self.pairs = state["heading"], state["var"], state["pairs"]


@pytest.fixture
def toy():
    register_estimator(PriorOnly)
    yield PriorOnly.name
    ESTIMATORS.pop(PriorOnly.name)


def test_a_registered_estimator_runs_live_and_in_replay(toy, tmp_path, capsys):
    d = tmp_path / "s"
    assert main(["run", "seek", "--estimator", toy, "--prior-heading", "30", "--prior-sd", "20", "--rate", "20",
                 "--duration", "1h", "--dwell", "2min", "--session", str(d), "--json"]) == 0
    live = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert live["estimator"] == toy
    assert live["heading_deg"] == pytest.approx(30.0) and live["heading_two_sigma_deg"] == pytest.approx(40.0)
    assert "ekf_heading_deg" in live  # the baselines ran beside it on the same pairs
    # it steered: the first omega+ dwell stood where its prior put east (90 - 30 deg)
    first = json.loads((d / "manifest.jsonl").read_text().splitlines()[1])
    assert first["dwells"][0]["stage_angle_deg"] == pytest.approx(60.0)
    assert main(["replay", str(d), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["heading_deg"] == live["heading_deg"]
    assert main(["replay", str(d), "--estimator", "batch-gn", "--json"]) == 0
    assert math.isfinite(json.loads(capsys.readouterr().out)["heading_deg"])


def test_a_name_is_registered_once(toy):
    class Other(PriorOnly):
        pass

    with pytest.raises(ValueError, match="taken"):
        register_estimator(Other)
