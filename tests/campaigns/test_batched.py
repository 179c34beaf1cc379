"""The batched engine (campaigns/batched.py) against the per-run path on the same seeds.

The per-run path (:func:`run_one`) is the live experiment's own objects (the dwell-mean rig,
the seek, ``best``) one run at a time; the batched engine steps a chunk's runs together.  They
must give the same runs: the same pairs, the same time, the same heading and 2-sigma after
every pair, to rounding.  A difference in any draw, any move, any step of the fit or of the
protocol shows as a difference of degrees, not of 1e-10.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from gyrocompass.campaigns.batched import run_batch, run_chunk_batched, unsupported
from gyrocompass.campaigns.runs import make_specs, run_one, spec_chunks
from gyrocompass.cli.configs import experiment_config, sim_rig_config
from gyrocompass.cli.main import main
from gyrocompass.devices.sim.stage import StageSpec
from gyrocompass.io.sensor_files import load_sensor

RIG = sim_rig_config("sim", sensor=None, rate_hz=None, latitude_deg=61.449, seed=0, heading_of_zero_deg=0.0)


def _config(rig, **values):
    base = {"dwell_s": 300.0, "settle_s": None, "duration_s": 8 * 3600.0, "tilt_compensation": True,
            "estimator": "best"}
    return experiment_config("seek", rig, {**base, **values}, {})


GLS_KEYS = ("variance_factor", "fitted_latitude_deg", "noise_two_sigma_deg", "temperature_two_sigma_deg",
            "stage_two_sigma_deg")
EKF_KEYS = ("ekf_heading_deg", "ekf_heading_two_sigma_deg", "batch_gn_heading_deg", "batch_gn_heading_two_sigma_deg",
            "ekf_mean_nis", "ekf_nis_bound")


def _same_runs(specs, name="best", keys=GLS_KEYS):
    """Every run of the batched engine is the per-run path's, pair by pair."""
    assert unsupported(specs) is None
    batched = run_batch(specs)
    for spec, got in zip(specs, batched):
        want = run_one(spec)
        a, b = want.finals[name], got.finals[name]
        assert set(a) - {"tilt"} == set(b), spec.index  # the tilt's summary is left out (the module notes)
        assert (a["pairs"], a.get("quadrant_ambiguous"), a.get("warning")) == (b["pairs"], b.get("quadrant_ambiguous"),
                                                                               b.get("warning")), spec.index
        assert b["elapsed_s"] == pytest.approx(a["elapsed_s"], abs=1e-6)
        for key in ("heading_deg", "heading_two_sigma_deg", "error_deg", *keys):
            assert b[key] == pytest.approx(a[key], abs=1e-6), (spec.index, key)
        rows_a, rows_b = want.series[name], got.series[name]
        assert len(rows_a) == len(rows_b)
        for ra, rb in zip(rows_a, rows_b):
            assert rb == pytest.approx(ra, abs=1e-6)


def test_the_batched_seek_is_the_per_run_seek_on_the_same_seeds():
    """The paper's 8-h seek, uniform random starts, every lab error of the default rig on."""
    _same_runs(make_specs("seek", _config(RIG), RIG, 24, root_seed=41, initial_offset_deg=None))


def test_the_papers_ekf_is_the_per_run_seek_on_the_same_seeds():
    """The paper's loop (fig. 7): the EKF steers from the stated prior; its checks (the
    innovations, the batch refit of the same pairs, the mirror) in the result.  From 90 deg off
    east, and from uniform starts (where the stated prior is wrong and the checks warn)."""
    cfg = _config(RIG, estimator="paper-ekf")
    _same_runs(make_specs("seek", cfg, RIG, 16, root_seed=5, initial_offset_deg=90.0), "paper-ekf", EKF_KEYS)
    short = _config(RIG, estimator="paper-ekf", duration_s=2 * 3600.0)
    _same_runs(make_specs("seek", short, RIG, 16, root_seed=6, initial_offset_deg=None), "paper-ekf", EKF_KEYS)


@pytest.mark.parametrize("positions", [4, 8])
def test_indexing_is_the_per_run_indexing_on_the_same_seeds(positions):
    """N positions in a fixed order, best's fit, nothing steering; with uniform true headings."""
    cfg = experiment_config("indexing", RIG, {"dwell_s": 300.0, "duration_s": 4 * 3600.0, "positions": positions}, {})
    specs = make_specs("indexing", cfg, RIG, 12, root_seed=positions, initial_offset_deg=None)
    _same_runs(specs, "indexing", ())


def test_the_same_with_a_mis_known_gyro_a_start_dwell_and_a_stage_with_backlash():
    """The estimator told a gyro 30 % quieter than it is (its variance factor high: the bias-step
    search runs, on the runs handed to best itself), a shorter start dwell, no settling time,
    a stage with backlash and larger positioning errors, no tilt compensation, a fixed start."""
    rig = replace(RIG, stage=StageSpec(backlash_deg=0.02, stage_position_sd_deg=0.02, speed_deg_s=15.0))
    told = load_sensor("scc1300-d02")
    told = replace(told, arw_deg_rth=told.arw_deg_rth * 0.7, bias_instability_deg_h=told.bias_instability_deg_h * 0.7)
    cfg = _config(rig, sensor=told, start_dwell_s=40.0, settle_s=0.5, tilt_compensation=False, duration_s=4 * 3600.0)
    _same_runs(make_specs("seek", cfg, rig, 16, root_seed=7, initial_offset_deg=30.0))


def test_the_same_in_a_lab_with_spikes_and_bias_steps():
    """Spikes and bias steps: best leaves dwells out and fits steps, on the runs handed to it."""
    from gyrocompass.campaigns import batched

    rig = replace(RIG, spikes=replace(RIG.spikes, per_hour=0.5, steps_per_hour=0.5, step_deg_s=0.005))
    specs = make_specs("seek", _config(rig), rig, 16, root_seed=12, initial_offset_deg=None)
    _same_runs(specs)
    batch = batched._Batch(specs[0], [s.rig.seed for s in specs], [s.rig.truth.heading_of_zero_deg for s in specs])
    batch.run()
    kept = list(batch.handed.values())
    assert any(e.excluded for e in kept) and any(e.steps for e in kept)  # both paths were taken


def test_a_chunk_of_runs_gives_the_tables_and_summary_of_the_per_run_chunk():
    from gyrocompass.campaigns.results_dir import run_chunk_tables

    cfg = _config(RIG, duration_s=2 * 3600.0)
    chunk = next(spec_chunks("seek", cfg, RIG, 12, 12, root_seed=3, initial_offset_deg=None))
    got, want = run_chunk_batched(chunk), run_chunk_tables(list(chunk))
    assert got.runs == want.runs == 12
    assert got.steps.column_names == want.steps.column_names
    assert got.steps["run"].to_pylist() == want.steps["run"].to_pylist()
    assert got.steps["step"].to_pylist() == want.steps["step"].to_pylist()
    assert got.steps["seed"].to_pylist() == want.steps["seed"].to_pylist()
    for c in ("t_s", "estimate", "sd", "error"):
        assert got.steps[c].to_pylist() == pytest.approx(want.steps[c].to_pylist(), abs=1e-6), c
    fa = [json.loads(x) for x in want.finals["json"].to_pylist()]
    fb = [json.loads(x) for x in got.finals["json"].to_pylist()]
    assert [x["heading_deg"] for x in fb] == pytest.approx([x["heading_deg"] for x in fa], abs=1e-6)
    sa, sb = want.summary.result()["estimators"]["best"], got.summary.result()["estimators"]["best"]
    assert sb["coverage_two_sigma"] == sa["coverage_two_sigma"]
    assert sb["final_abs_error_p95_deg"] == pytest.approx(sa["final_abs_error_p95_deg"], abs=1e-6)


def test_what_it_does_not_do_is_named():
    specs = make_specs("seek", _config(RIG), RIG, 2)
    assert unsupported(make_specs("seek", _config(RIG, estimator="gls"), RIG, 1)) is not None
    assert unsupported(make_specs("seek", _config(RIG, estimator="paper-ekf"), RIG, 1, estimators=("batch-gn",))) \
        is not None
    assert unsupported(make_specs("seek", _config(RIG, prior="sweep"), RIG, 1)) is not None
    assert unsupported([replace(specs[0], full_rate=True)]) is not None
    assert unsupported(make_specs("carousel", experiment_config("carousel", RIG, {}, {}), RIG, 1))
    assert unsupported(make_specs("earth-rate", experiment_config("earth-rate", RIG, {"dwell_s": 300.0, "known_heading_deg": 0.0}, {}), RIG, 1))
    with pytest.raises(ValueError, match="batched engine cannot"):
        run_batch(make_specs("seek", _config(RIG, estimator="gls"), RIG, 1))


def test_montecarlo_says_which_engine_and_exact_gives_the_same_summary(tmp_path, capsys):
    base = ["montecarlo", "--runs", "20", "--duration", "2h", "--initial-offset", "random", "--seed", "4",
            "--workers", "2"]
    assert main(base + ["--out", str(tmp_path / "a")]) == 0
    batched_line = capsys.readouterr().out
    assert "on the batched engine" in batched_line
    assert main(base + ["--exact", "--out", str(tmp_path / "b")]) == 0
    exact_line = capsys.readouterr().out
    assert "one run at a time (--exact)" in exact_line
    assert main(base + ["--json", "--out", str(tmp_path / "c")]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(base + ["--json", "--exact", "--out", str(tmp_path / "d")]) == 0
    b = json.loads(capsys.readouterr().out)
    assert (a["engine"], b["engine"]) == ("batched", "per-run")
    ea, eb = a["estimators"]["best"], b["estimators"]["best"]
    for k, v in eb.items():
        if isinstance(v, float) and math.isfinite(v):
            assert ea[k] == pytest.approx(v, rel=1e-9, abs=1e-9), k
    assert main(["montecarlo", "--runs", "2", "--protocol", "carousel", "--duration", "1h",
                 "--out", str(tmp_path / "e")]) == 0
    assert "one run at a time (only the seek and indexing are batched)" in capsys.readouterr().out


def test_a_resumed_campaign_gives_the_same_summary_to_the_bit(tmp_path, capsys):
    """Chunks lost with a killed driver are computed again, and the summary adds every chunk in
    chunk order (those finished before read back in their turn): the same figures to the bit."""
    base = ["montecarlo", "--runs", "40", "--duration", "2h", "--chunk", "10", "--initial-offset", "random",
            "--seed", "8", "--workers", "2", "--json"]

    def figures(out: str) -> dict:
        doc = json.loads(out)
        doc.pop("compute_s")
        return doc

    assert main(base + ["--out", str(tmp_path / "a")]) == 0
    whole = figures(capsys.readouterr().out)
    assert main(base + ["--out", str(tmp_path / "b")]) == 0
    capsys.readouterr()
    for k in (0, 2):  # as a driver killed before these were written leaves the directory
        for sub in ("steps", "finals"):
            (tmp_path / "b" / sub / f"chunk-{k:06d}.parquet").unlink()
    assert main(base + ["--out", str(tmp_path / "b")]) == 0
    assert figures(capsys.readouterr().out) == whole


def test_plan_verify_and_indexing_campaigns_run_on_the_engine(tmp_path, capsys):
    """``plan --verify`` measures its seek on the batched engine and says so; an indexing
    campaign runs on it too."""
    assert main(["plan", "--latitude", "61.449", "--target-two-sigma", "10", "--protocol", "seek", "--verify", "40",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["verify"]["engine"] == "batched" and doc["verify"]["runs"] == 40
    assert 0.8 <= doc["verify"]["coverage_two_sigma"] <= 1.0
    assert main(["montecarlo", "--runs", "8", "--protocol", "indexing", "--duration", "1h", "--initial-offset",
                 "random", "--out", str(tmp_path / "i")]) == 0
    assert "8 runs of indexing" in capsys.readouterr().out
    assert main(["montecarlo", "--runs", "8", "--protocol", "indexing", "--duration", "1h", "--initial-offset",
                 "random", "--out", str(tmp_path / "j"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["engine"] == "batched"


def test_a_campaign_too_short_for_an_estimate_and_a_dwell_of_one_sample_say_so(tmp_path, capsys):
    """Runs that end before their estimator has a heading: one line per estimator, not a
    traceback; a dwell of one sample (its mean temperature over no time is the temperature then),
    on both engines."""
    from gyrocompass.core.physics.gyro_model import EnvironmentSpec

    env = EnvironmentSpec(daily_amplitude_c=1.0)
    assert env.mean_temperature_c(600.0, 600.0) == pytest.approx(float(env.temperature_c(600.0)))
    assert env.mean_temperature_c(np.array([600.0, 0.0]), np.array([600.0, 7200.0]))[0] == \
        pytest.approx(float(env.temperature_c(600.0)))
    for extra in ([], ["--exact"]):
        assert main(["montecarlo", "--runs", "4", "--duration", "10min", "--out", str(tmp_path / f"s{len(extra)}"),
                     *extra]) == 0
        assert "best: no run gave an estimate within" in capsys.readouterr().out
        assert main(["montecarlo", "--runs", "4", "--duration", "10min", "--dwell", "1s", "--rate", "1",
                     "--out", str(tmp_path / f"r{len(extra)}"), *extra]) == 0
        assert "runs of seek" in capsys.readouterr().out
