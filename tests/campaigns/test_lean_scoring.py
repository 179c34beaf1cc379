"""A campaign computes only what it scores, and its runs report what a session's seek reports.

A campaign's seek runs the estimators it scores and the one that steers (and, for the paper's EKF,
the batch refit its checks compare with); a session's runs every baseline beside the chosen one.
On the same simulated rig and seed both must give the same reported heading, 2-sigma and warning.
"""

import pytest

from gyrocompass.analysis.scoring import score
from gyrocompass.campaigns.runs import make_specs, run_one
from gyrocompass.core.conventions import SECONDS_PER_HOUR
from gyrocompass.devices.sim.dwell_means import FastSimRig
from gyrocompass.devices.sim.sim_rig import SimRigConfig
from gyrocompass.devices.sim.world import Truth
from gyrocompass.experiments.seek import Seek, SeekConfig
from gyrocompass.io.sensor_files import load_sensor
from gyrocompass.sessions.runner import run_experiment

SPEC = load_sensor("scc1300-d02").with_changes(sample_rate_hz=20.0, bandwidth_hz=10.0)
RIG = SimRigConfig(sensor=SPEC, truth=Truth(61.449, 0.0))
REPORTED = ("heading_deg", "heading_two_sigma_deg", "warning", "quadrant_ambiguous", "pairs", "elapsed_s", "error_deg")


@pytest.mark.parametrize("estimator,offset", [("best", 90.0), ("paper-ekf", 180.0), ("batch-gn", 90.0),
                                              ("sine-fit", 30.0)])
def test_a_campaigns_run_reports_what_a_sessions_seek_reports(estimator, offset):
    cfg = SeekConfig(latitude_deg=61.449, sensor=SPEC, duration_s=3 * SECONDS_PER_HOUR, estimator=estimator)
    for spec in make_specs("seek", cfg, RIG, 3, root_seed=11, initial_offset_deg=offset):
        lean = run_one(spec).finals[estimator]
        full = Seek(cfg)
        assert set(full.estimator_names) >= {"paper-ekf", "batch-gn", estimator}
        outcome = run_experiment(full, FastSimRig(spec.rig), [])
        whole = score(outcome.result, spec.rig.truth.heading_of_zero_deg)
        for key in REPORTED:
            assert lean.get(key) == whole.get(key), key
    # and it ran less: the campaign's seek of `best` runs `best` alone
    assert Seek.scoring(cfg, [estimator]).estimator_names == {
        "best": ["best"], "paper-ekf": ["paper-ekf", "batch-gn"], "batch-gn": ["batch-gn", "paper-ekf"],
        "sine-fit": ["sine-fit", "paper-ekf", "batch-gn"]}[estimator]
