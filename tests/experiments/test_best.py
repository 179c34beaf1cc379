"""The default north finder (``best``: ``gls`` with outlier screening) from any start: never confidently wrong, its
2-sigma honest at 1, 2 and 8 h, with the sensor file right and 30 % off, and what it reports.

Each claim is checked over 200 runs (dwell-mean simulator, on the batched engine, a tilted stage with backlash, the true
heading uniform over 360 deg, the stated prior at its default and so wrong for most runs).  The
coverage test passes when at least 178 of 200 runs lie inside their reported 2-sigma: an interval
that covers 95.45 % passes with probability 0.99998, one that covers 85 % with probability 0.068
(binomial).  docs/north-finding.md has the 1000-run figures.
"""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np
import pytest

from gyrocompass.campaigns.batched import run_batch
from gyrocompass.campaigns.runs import campaign, spec_chunks
from gyrocompass.cli.main import main
from gyrocompass.core.conventions import SECONDS_PER_HOUR
from gyrocompass.devices.sim.sim_rig import SimRigConfig
from gyrocompass.devices.sim.stage import StageSpec
from gyrocompass.devices.sim.world import Truth
from gyrocompass.experiments.seek import SeekConfig
from gyrocompass.io.sensor_files import load_sensor

LAT = 61.449
SPEC = load_sensor("scc1300-d02")
RIG = SimRigConfig(sensor=SPEC, truth=Truth(LAT, 0.0, stage_tilt_deg=0.05, stage_tilt_azimuth_deg=30.0),
                   stage=StageSpec(backlash_deg=0.02))
RUNS, NEED = 200, 178


def _campaign(cfg, seed):
    """The runs' results on the batched engine, the same runs as one at a time
    (tests/campaigns/test_batched.py)."""
    chunks = spec_chunks("seek", cfg, RIG, RUNS, RUNS // 2, root_seed=seed, initial_offset_deg=None)
    with ProcessPoolExecutor(max_workers=2) as ex:
        return [r.finals["best"] for part in campaign(None, ex, chunks=chunks, task=run_batch) for r in part]


def _finals(hours: float, sensor=SPEC, seed: int = 15):
    cfg = SeekConfig(latitude_deg=LAT, sensor=sensor, duration_s=hours * SECONDS_PER_HOUR)
    assert cfg.estimator == "best"  # the default
    return _campaign(cfg, seed)


def _check(finals, what):
    err = np.array([f["error_deg"] for f in finals])
    two = np.array([f["heading_two_sigma_deg"] for f in finals])
    inside = int(np.sum(np.abs(err) <= two))
    assert inside >= NEED, (what, inside)
    # confidently wrong would be a small 2-sigma far from the truth: none
    assert not np.any((np.abs(err) > 2 * two) & (two < 30)), (what, err[np.abs(err) > 2 * two])
    # ambiguous runs say so (and their 2-sigma spans the other quadrant)
    for f in finals:
        if f.get("quadrant_ambiguous"):
            assert "quadrant is not settled" in f["warning"] and f["heading_two_sigma_deg"] > 60
    return err, two


@pytest.mark.slow
@pytest.mark.parametrize("hours", [1.0, 2.0, 8.0])
def test_never_confidently_wrong_from_any_start(hours):
    err, two = _check(_finals(hours), f"{hours} h")
    if hours >= 2:
        assert np.all(np.abs(err) < 30)  # no run in the wrong quadrant
    if hours == 8:
        # unbiased: within three standard errors of zero, and below a tenth of the sigma
        # (the stage's 0.05 deg tilt alone shifts it by tan(lat) x tilt x sin(...) ~ 0.08 deg)
        assert abs(err.mean()) < 0.1 * np.median(two) / 2 + 3 * err.std() / np.sqrt(err.size)


@pytest.mark.slow
@pytest.mark.parametrize("noise,temp", [(1.3, 1.5), (0.7, 0.5)])
def test_honest_with_a_sensor_file_thirty_percent_off(noise, temp):
    told = replace(SPEC, arw_deg_rth=SPEC.arw_deg_rth * noise, bias_instability_deg_h=SPEC.bias_instability_deg_h * noise,
                   rrw_deg_h_rth=SPEC.rrw_deg_h_rth * noise, temp_coeff_deg_s_per_c=SPEC.temp_coeff_deg_s_per_c * temp)
    _check(_finals(8.0, sensor=told, seed=16), f"file x{noise} noise, x{temp} temperature coefficient")


def test_the_result_states_its_uncertainty_budget_and_checks_the_latitude(tmp_path, capsys):
    assert main(["run", "seek", "--rate", "20", "--duration", "4h", "--true-heading", "-137", "--seed", "4",
                 "--session", str(tmp_path / "s"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["estimator"] == "best" and not doc["quadrant_ambiguous"]
    assert abs(doc["error_deg"]) < doc["heading_two_sigma_deg"]
    for key in ("noise_two_sigma_deg", "temperature_two_sigma_deg", "stage_two_sigma_deg"):
        assert doc[key] >= 0
    total = np.sqrt(doc["noise_two_sigma_deg"] ** 2 + doc["temperature_two_sigma_deg"] ** 2 + doc["stage_two_sigma_deg"] ** 2)
    assert doc["heading_two_sigma_deg"] >= total  # the Student quantile widens, never narrows
    assert abs(doc["fitted_latitude_deg"] - LAT) < doc["fitted_latitude_two_sigma_deg"] + 1.0
    # replay reproduces it from the samples
    assert main(["replay", str(tmp_path / "s"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["heading_deg"] == doc["heading_deg"]


def test_a_wrong_latitude_is_called_out():
    import math

    from gyrocompass.core.physics.earth import horizontal_earth_rate_rad_s
    from gyrocompass.core.estimation.measurements import Dwell, difference_pair
    from gyrocompass.experiments.seek import Seek

    # the lab is at 30 deg but the user says 61.449; dwells at N, E, S, W give the amplitude
    seek = Seek(SeekConfig(latitude_deg=LAT, sensor=SPEC))
    est = seek._new_tracker().estimators["best"]
    est.start(0.0, math.pi**2, 0.0)
    a_true = float(horizontal_earth_rate_rad_s(math.radians(30.0)))
    rng = np.random.default_rng(1)
    t = 0.0
    for k in range(12):
        ang = 90.0 * (k % 2)
        dwells = []
        for b in (ang, ang + 180.0):
            mu = math.degrees(a_true * math.cos(math.radians(b + 10.0))) + 1e-4 * rng.standard_normal()
            dwells.append(Dwell(t, t + 300.0, b, mu, 25.0 + 0.01 * k, 6000, 600))
            t += 320.0
        est.predict(0.0)
        est.update(difference_pair(*dwells))
    diag = est.diagnostics()
    assert abs(diag["fitted_latitude_deg"] - 30.0) < diag["fitted_latitude_two_sigma_deg"] + 1.0
    assert diag["fitted_latitude_two_sigma_deg"] < 10.0
    assert "the data put the latitude at" in seek.diagnosed(diag, None)["warning"]


def test_one_pair_reports_no_heading_rather_than_borrow_one(tmp_path, capsys):
    # one reversal pair cannot tell the quadrant: best says so and shows no heading, where the
    # paper EKF's 2-sigma from its stated prior would be borrowed confidence
    assert main(["run", "seek", "--rate", "20", "--duration", "10min", "--true-heading", "137", "--seed", "1",
                 "--session", str(tmp_path / "s"), "--json"]) == 0
    out = capsys.readouterr()
    doc = json.loads(out.out.strip().splitlines()[-1])
    assert doc["pairs"] == 1 and doc["estimator"] == "best" and doc["quadrant_ambiguous"]
    assert "heading_deg" not in doc and "heading_two_sigma_deg" not in doc
    assert "no heading yet" in doc["warning"] and "no heading yet" in out.err
    # the EKF's figures stay in the record, under its own name
    assert "ekf_heading_deg" in doc
    # a second pair, a quarter turn on, gives a heading
    assert main(["run", "seek", "--rate", "20", "--duration", "25min", "--true-heading", "137", "--seed", "1",
                 "--session", str(tmp_path / "s2"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["pairs"] == 2 and doc["heading_two_sigma_deg"] > 0
    assert abs(doc["error_deg"]) <= doc["heading_two_sigma_deg"] or doc["quadrant_ambiguous"]


@pytest.mark.slow
@pytest.mark.parametrize("hours", [1.0, 2.0])
def test_short_start_dwells_keep_the_two_sigma_honest(hours):
    # the quarter-turn start on 40-s dwells, then 120-s dwells at east (--start-dwell): the
    # quadrant is settled from less data, and a wrong call must show in the coverage
    cfg = SeekConfig(latitude_deg=LAT, sensor=SPEC, duration_s=hours * SECONDS_PER_HOUR, dwell_s=120.0, settle_s=2.0,
                     start_dwell_s=40.0)
    _check(_campaign(cfg, 21), f"start dwell 40 s, {hours} h")


def test_the_start_pairs_take_the_start_dwell_and_a_checkpoint_keeps_that_it_is_starting(tmp_path, capsys):
    args = ["run", "seek", "--rate", "10", "--dwell", "2min", "--start-dwell", "40s", "--settle", "2s",
            "--duration", "30min", "--seed", "3", "--json"]
    assert main(args + ["--session", str(tmp_path / "s")]) == 0
    capsys.readouterr()
    recs = [json.loads(line) for line in (tmp_path / "s" / "manifest.jsonl").read_text().splitlines()]
    lengths = [round(d["t_end_s"] - d["t_start_s"]) for r in recs if r["type"] == "step" for d in r["dwells"]]
    # two pairs a quarter turn apart on the start dwell (the quadrant settled), then the dwell
    assert lengths[:4] == [40] * 4 and set(lengths[4:]) == {120}, lengths
    # the budget knows the next pair is longer than the start pairs: a 10-min run of 5-min dwells
    # after two 40-s start pairs stops there, within its budget, and does not start a 10-min pair
    assert main(["run", "seek", "--rate", "10", "--dwell", "5min", "--start-dwell", "40s", "--duration", "10min",
                 "--session", str(tmp_path / "b"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["pairs"] == 2 and doc["elapsed_s"] <= 600.0
    # a resumed seek picks the dwell its state says: still starting, or not
    from gyrocompass.experiments.seek import Seek

    seek = Seek(SeekConfig(latitude_deg=LAT, sensor=SPEC, dwell_s=120.0, start_dwell_s=40.0))
    state = seek.initial_state(0.0)
    back = seek.state_from_dict(json.loads(json.dumps(seek.state_to_dict(state))))
    assert state.starting and back.starting and seek._next(back)[1] == 40.0
