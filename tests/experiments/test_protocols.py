"""The paper's protocols on the simulated rig: results, replay and reports."""

import json

import numpy as np
import pytest

from gyrocompass.cli.main import main


def _run(capsys, *args):
    assert main(["run", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_sweep_finds_the_heading_and_the_earth_rate(tmp_path, capsys):
    doc = _run(capsys, "sweep", "--rate", "20", "--dwell", "2min", "--true-heading", "30", "--seed", "4",
               "--session", str(tmp_path / "sw"))
    assert doc["pairs"] == 46  # 450 deg in 10 deg steps
    assert abs(doc["error_deg"]) < max(2 * doc["heading_two_sigma_deg"], 3.0)
    assert doc["earth_rate_deg_s"] == pytest.approx(doc["theoretical_earth_rate_deg_s"], rel=0.25)


def test_earth_rate_protocol_and_report(tmp_path, capsys):
    doc = _run(capsys, "earth-rate", "--rate", "20", "--duration", "4h", "--seed", "2", "--session", str(tmp_path / "e"))
    for key in ("earth_rate_deg_s", "earth_rate_two_sigma_deg_s", "theoretical_earth_rate_deg_s"):
        assert key in doc
    # WGS84 7.292115e-5 rad/s x cos(61.449 deg), in deg/s
    assert doc["theoretical_earth_rate_deg_s"] == pytest.approx(1.997e-3, abs=5e-7)
    # and the estimate holds it: within 3 sigma (an honest filter fails this 0.3 % of the time;
    # the 2-sigma's coverage over 100 runs is tests/experiments/test_reproduction.py's)
    assert abs(doc["earth_rate_deg_s"] - 1.997e-3) < 1.5 * doc["earth_rate_two_sigma_deg_s"]
    assert doc["earth_rate_two_sigma_deg_s"] < 0.5 * 1.997e-3  # 4 h say something
    assert main(["report", str(tmp_path / "e"), "--out", str(tmp_path / "e.html")]) == 0
    html = (tmp_path / "e.html").read_text()
    assert html.count("data:image/png;base64,") >= 2 and "fig. 5" in html
    summary = json.loads((tmp_path / "e.json").read_text())
    assert summary["protocol"] == "earth-rate" and summary["status"] == "completed"


def test_seek_replay_reproduces_and_other_estimators_run(tmp_path, capsys):
    d = tmp_path / "sk"
    live = _run(capsys, "seek", "--rate", "20", "--duration", "3h", "--dwell", "3min", "--seed", "5", "--session", str(d))
    assert main(["replay", str(d), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["heading_deg"] == live["heading_deg"] and rep["heading_two_sigma_deg"] == live["heading_two_sigma_deg"]
    assert main(["replay", str(d), "--estimator", "batch-gn", "--json"]) == 0
    gn = json.loads(capsys.readouterr().out)
    assert abs(gn["error_deg"]) < 3 * max(gn["heading_two_sigma_deg"], 1.0)
    assert main(["replay", str(d), "--settle", "30s", "--json"]) == 0
    trimmed = json.loads(capsys.readouterr().out)
    # a sixth of every dwell left out: the same heading within the live 2-sigma (what --settle
    # removes is checked sample by sample in the test below)
    assert trimmed["pairs"] == live["pairs"]
    assert abs(trimmed["heading_deg"] - live["heading_deg"]) < live["heading_two_sigma_deg"]
    assert main(["report", str(d), "--out", str(tmp_path / "sk.html")]) == 0
    assert "fig. 7" in (tmp_path / "sk.html").read_text()
    # a settling as long as the dwells leaves nothing: said as such (it was "no gyro samples")
    capsys.readouterr()
    assert main(["replay", str(d), "--settle", "3min"]) == 2
    assert "--settle 180 s leaves nothing of the session's 180-s dwells" in capsys.readouterr().err


def test_a_replays_extra_settling_leaves_out_the_first_seconds_of_each_dwell(tmp_path, capsys):
    # read the recorded rows with pyarrow, apart from the package's own dwell code, and compare
    import pyarrow.parquet as pq

    from gyrocompass.sessions.reader import open_session
    from gyrocompass.core.records.samples import CHANNEL_RATE, PHASE_DWELL

    d = tmp_path / "st"
    _run(capsys, "seek", "--rate", "20", "--duration", "20min", "--dwell", "2min", "--seed", "3", "--session", str(d))
    full = [dw for _, dw in open_session(d).recorded_dwells()]
    cut = [dw for _, dw in open_session(d).recorded_dwells(skip_s=30.0)]
    means = []
    for seg in sorted((d / "segments").glob("*.parquet")):
        t = pq.read_table(seg).to_pydict()
        rows = [(ti, r) for ti, r, ph, ch in zip(t["time_s"], t["rate_deg_s"], t["phase"], t["channel"])
                if ph == PHASE_DWELL and ch == CHANNEL_RATE]
        if rows:
            kept = [r for ti, r in rows if ti >= rows[0][0] + 30.0 - 1e-9]
            means.append((len(kept), sum(kept) / len(kept)))
    assert len(means) == len(cut) == len(full) >= 4
    for dw_full, dw_cut, (n, mean) in zip(full, cut, means):
        assert dw_full.n - dw_cut.n == 30 * 20  # 30 s at 20 Hz
        assert dw_cut.n == n and dw_cut.rate_deg_s == pytest.approx(mean, rel=1e-12, abs=1e-15)


def test_seek_with_a_sweep_prior(tmp_path, capsys):
    doc = _run(capsys, "seek", "--prior", "sweep", "--rate", "20", "--duration", "3h", "--dwell", "3min",
               "--true-heading", "-120", "--seed", "6", "--session", str(tmp_path / "sp"))
    assert "sweep_prior" in doc
    assert abs(doc["error_deg"]) < max(2.5 * doc["heading_two_sigma_deg"], 5.0)


def test_characterize_gives_the_allan_verdict(tmp_path, capsys):
    # the paper's gyro over 4 h: the curve still falls below a fifth of the Earth rate, but its
    # interval does not: inconclusive, with the record that would decide; that record decides
    doc = _run(capsys, "characterize", "--rate", "50", "--duration", "4h", "--session", str(tmp_path / "c"))
    assert doc["n_samples"] > 700_000
    v = doc["allan"]["verdict"]
    assert v["status"] == "inconclusive" and v["can_gyrocompass"] is False and v["heading_two_sigma_deg"] is None
    hours = int(np.ceil(v["record_needed_s"] / 3600))
    assert 4 < hours < 100
    long = _run(capsys, "characterize", "--rate", "25", "--duration", f"{hours}h", "--session", str(tmp_path / "c2"))
    assert long["allan"]["verdict"]["status"] == "can"
    assert main(["report", str(tmp_path / "c"), "--out", str(tmp_path / "c.html")]) == 0
    assert "fig. 1" in (tmp_path / "c.html").read_text()


def test_every_move_and_the_temperature_are_recorded(tmp_path, capsys):
    d = tmp_path / "m"
    _run(capsys, "seek", "--rate", "20", "--duration", "30min", "--dwell", "2min", "--session", str(d))
    man = [json.loads(l) for l in (d / "manifest.jsonl").read_text().splitlines()]
    moves = [m for r in man if r["type"] == "step" for m in r["moves"]]
    assert moves and all({"commanded_deg", "read_back_after_deg"} <= set(m) for m in moves)
    assert all(abs(m["read_back_after_deg"] - round(m["commanded_deg"] / 0.01) * 0.01) < 1e-9 for m in moves)
    import pyarrow.parquet as pq

    t = pq.read_table(d / "segments" / "000003.parquet")
    assert np.isfinite(t["temperature_c"].to_numpy()).all()


@pytest.mark.parametrize("args,match", [
    (["seek", "--latitude", "90"], "pole"),
    (["seek", "--dwell", "-1min"], "must be > 0"),
    (["seek", "--rig", "/nonexistent.toml"], "no such file"),
    (["seek", "--sensor", "unobtainium"], "neither a preset"),
    (["seek", "--seed", "-1"], "not in the range"),
    (["seek", "--duration", "10s"], "shorter than the 2 dwells"),
    (["earth-rate", "--duration", "15min"], "shorter than the 4 dwells"),
    (["sweep", "--duration", "20min"], "shorter than the 6 dwells"),
    (["sweep", "--rate", "20", "--duration", "1h"], "holds at most 5 of the sweep's 46 positions (40 of its 450 deg"),
    (["seek", "--initial-offset", "nan"], "--initial-offset nan must be a finite angle"),
    # a float cannot add a stage angle to these: every position sensed the same rate, silently
    (["seek", "--true-heading", "1e308"], "--true-heading 1e+308 must lie within +-1e+06 deg"),
    (["seek", "--initial-offset", "-2e6"], "--initial-offset -2e+06 must lie within +-1e+06 deg"),
    (["carousel", "--travel", "2e6"], "--travel 2000000.0 must be at most 1e+06 deg"),
    (["seek", "--target-two-sigma", "-1"], "must be > 0"),
])
def test_bad_run_arguments(tmp_path, capsys, args, match):
    assert main(["run", *args, "--session", str(tmp_path / "x")]) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("gyrocompass: warning:")]
    assert len(err) == 1 and match in err[0]


def test_existing_session_is_not_overwritten(tmp_path, capsys):
    d = tmp_path / "s"
    _run(capsys, "seek", "--rate", "20", "--duration", "20min", "--dwell", "2min", "--session", str(d))
    assert main(["run", "seek", "--session", str(d)]) == 2
    assert "already exists" in capsys.readouterr().err


def test_rig_file(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text('[rig]\nkind = "sim"\nseed = 9\nsensor = "hg1700"\nlatitude_deg = 45.0\n'
                   '[truth]\nheading_of_zero_deg = 10.0\n[stage]\nstage_position_sd_deg = 0.001\n')
    doc = _run(capsys, "seek", "--rig", str(rig), "--rate", "20", "--duration", "1h", "--dwell", "2min",
               "--session", str(tmp_path / "r"))
    assert doc["true_heading_deg"] == 10.0
    rig.write_text('[rig]\nkind = "velmex"\n')
    assert main(["run", "seek", "--rig", str(rig), "--session", str(tmp_path / "r2")]) == 2
    assert "no driver" in capsys.readouterr().err
    rig.write_text('[rig]\nkind = "sim"\n[truth]\nheading_of_zero_deg = 1e308\n')  # it ran, every position alike
    assert main(["run", "seek", "--rig", str(rig), "--session", str(tmp_path / "r3")]) == 2
    assert "heading_of_zero_deg=1e+308 must lie within +-1e+06 deg" in capsys.readouterr().err


def test_seek_with_batch_gn_reports_the_refit(tmp_path, capsys):
    doc = _run(capsys, "seek", "--estimator", "batch-gn", "--rate", "20", "--duration", "3h", "--dwell", "3min",
               "--seed", "5", "--session", str(tmp_path / "gn"))
    assert doc["estimator"] == "batch-gn" and "ekf_heading_deg" in doc
    assert main(["replay", str(tmp_path / "gn"), "--estimator", "batch-gn", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["heading_deg"] == pytest.approx(doc["heading_deg"], abs=1e-6)


def test_an_ekf_still_biased_by_its_start_is_flagged(tmp_path, capsys):
    # 2 h of 5-min pairs from a stated prior 90 deg wrong: too few pairs to outweigh the first
    # ones, which the EKF linearised far from the truth (measured: 20 of 20 seeds flagged, the
    # true error outside the EKF's 2-sigma in 16 of them; the 8-h paper setup: 1 of 60 flagged)
    assert main(["run", "seek", "--estimator", "paper-ekf", "--sensor", "adis16495", "--rate", "50", "--duration", "2h",
                 "--seed", "0", "--session", str(tmp_path / "b"), "--json"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out.strip().splitlines()[-1])
    gap = doc["ekf_heading_deg"] - doc["batch_gn_heading_deg"]
    assert abs(gap) > doc["heading_two_sigma_deg"] / 2 and "warning" in doc
    assert [l for l in cap.err.splitlines() if l.startswith("gyrocompass: warning: the EKF's heading lies")]
    # the batch fit of the same pairs holds the truth
    assert abs(doc["batch_gn_heading_deg"] - doc["true_heading_deg"]) <= doc["batch_gn_heading_two_sigma_deg"]
    assert main(["replay", str(tmp_path / "b"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["warning"] == doc["warning"] and rep["batch_gn_heading_deg"] == doc["batch_gn_heading_deg"]
    assert main(["report", str(tmp_path / "b"), "--out", str(tmp_path / "b.html")]) == 0
    assert "<b>Warning:</b> the EKF&#x27;s heading lies" in (tmp_path / "b.html").read_text()


@pytest.mark.parametrize("estimator", ["paper-ekf", "batch-gn"])
def test_a_target_two_sigma_stops_only_on_an_honest_one(tmp_path, capsys, estimator):
    # adis16495 from 90 deg off east: the EKF's 2-sigma falls below 3 deg within about an hour
    # while it still carries the bias of its start (it then missed the truth in 20 of 20 seeds)
    doc = _run(capsys, "seek", "--sensor", "adis16495", "--rate", "50", "--duration", "8h", "--seed", "0",
               "--target-two-sigma", "3", "--estimator", estimator, "--session", str(tmp_path / estimator))
    # the budget ends a run within it, at most a pair (about 640 s here) before its end
    stopped_early = doc["elapsed_s"] < 8 * 3600 - 700
    assert doc["elapsed_s"] <= 8 * 3600
    if estimator == "batch-gn":
        assert stopped_early and doc["heading_two_sigma_deg"] <= 3.0
    assert not (stopped_early and "warning" in doc)
    assert abs(doc["error_deg"]) <= doc["heading_two_sigma_deg"]


def test_a_prior_in_the_wrong_quadrant_is_flagged_and_a_sweep_prior_fixes_it(tmp_path, capsys):
    # the stage zero points west but the stated prior says east: the first pair cannot tell them
    # apart (cos is zero at both), the covariance collapses, and the EKF walks off too slowly to
    # recover in 8 h (measured over 20 seeds: none inside the 2-sigma, 19 flagged by the
    # innovation test; from a sweep prior: all 20 inside, none flagged)
    assert main(["run", "seek", "--estimator", "paper-ekf", "--rate", "20", "--initial-offset", "180", "--seed", "1",
                 "--session", str(tmp_path / "w"), "--json"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out.strip().splitlines()[-1])
    assert abs(doc["error_deg"]) > doc["heading_two_sigma_deg"]
    assert doc["ekf_mean_nis"] > doc["ekf_nis_bound"] and "innovations contradict" in doc["warning"]
    assert "gyrocompass: warning: the EKF's innovations contradict" in cap.err
    fixed = _run(capsys, "seek", "--estimator", "paper-ekf", "--rate", "20", "--initial-offset", "180", "--seed", "1",
                 "--prior", "sweep",
                 "--session", str(tmp_path / "s"))
    assert "warning" not in fixed and abs(fixed["error_deg"]) <= fixed["heading_two_sigma_deg"]


def test_a_short_run_of_the_paper_ekf_in_the_wrong_quadrant_says_so(tmp_path, capsys):
    """An hour is too short for the innovation test (it looks at the later half of the pairs),
    and its error of about 170 deg lay inside a 10-deg 2-sigma with no word.  The EKF holds its
    pairs near one direction, which fits the mirror heading as well as the truth: the batch fit of
    the same pairs finds the mirror, and the result says the quadrant rests on the prior.  Over
    six seeds every run is in the wrong quadrant and every one is flagged."""
    for seed in range(6):
        doc = _run(capsys, "seek", "--estimator", "paper-ekf", "--rate", "20", "--initial-offset", "180", "--seed",
                   str(seed), "--duration", "1h", "--session", str(tmp_path / f"w{seed}"))
        assert abs(doc["error_deg"]) > 90 and abs(doc["error_deg"]) > doc["heading_two_sigma_deg"]
        assert doc["quadrant_ambiguous"] is True and "do not settle the quadrant" in doc["warning"], doc


def test_earth_rate_turns_back_and_forth_so_no_cable_winds_up(tmp_path, capsys):
    from gyrocompass.experiments.earth_rate import EarthRateConfig
    from gyrocompass.io.sensor_files import load_sensor

    angles = {}
    for turns in ("back-and-forth", "one-way"):
        d = tmp_path / turns
        args = ["earth-rate", "--rate", "20", "--duration", "3h", "--dwell", "2min", "--seed", "2", "--session", str(d)]
        doc = _run(capsys, *args, *(["--turns", turns] if turns == "one-way" else []))
        assert abs(doc["earth_rate_deg_s"] - 1.997e-3) < 1.5 * doc["earth_rate_two_sigma_deg_s"]
        man = [json.loads(line) for line in (d / "manifest.jsonl").read_text().splitlines()]
        angles[turns] = [m["commanded_deg"] for r in man if r["type"] == "step" for m in r["moves"]]
        headings = [dw["heading_deg"] for r in man if r["type"] == "step" for dw in r["dwells"]]
        assert sorted(set(headings)) == [0.0, 90.0, 180.0, 270.0]
    # 3 h of 2-min dwells: about 80 quarter turns; back and forth never beyond 270 deg of travel
    assert max(angles["back-and-forth"]) - min(angles["back-and-forth"]) <= 270.0 + 1e-9
    assert max(angles["one-way"]) > 15 * 360.0  # one way: more than 15 turns of cable
    # a session written before the option existed turned one way, and is replayed so
    cfg = EarthRateConfig(latitude_deg=61.449, sensor=load_sensor("scc1300-d02"), known_heading_deg=0.0).as_dict()
    del cfg["turns"]
    assert EarthRateConfig.from_dict(cfg).turns == "one-way"


@pytest.mark.parametrize("args,match", [
    (["characterize", "--duration", "1s"], "an Allan analysis needs at least 1000"),  # 20 samples were taken
    (["characterize", "--dwell", "2min"], "--dwell does not apply to characterize"),
    (["characterize", "--settle", "5s"], "--settle does not apply to characterize"),
    (["sweep", "--span", "0"], "needs at least three"),  # one pair, no fit, exit 0
    (["sweep", "--span", "10"], "needs at least three"),
])
def test_nonsense_a_protocol_cannot_use_is_refused(tmp_path, capsys, args, match):
    assert main(["run", *args, "--rate", "20", "--session", str(tmp_path / "s")]) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if "warning" not in line]
    assert len(err) == 1 and match in err[0], err
    assert not (tmp_path / "s").exists()


def test_a_settling_longer_than_the_dwell_is_warned_about(tmp_path, capsys):
    doc = _run(capsys, "seek", "--rate", "20", "--duration", "30min", "--dwell", "1min", "--settle", "2min",
               "--session", str(tmp_path / "s"))
    assert doc["status"] == "completed"
    capsys.readouterr()
    assert main(["run", "seek", "--rate", "20", "--duration", "30min", "--dwell", "1min", "--settle", "2min",
                 "--session", str(tmp_path / "t")]) == 0
    assert "the settling (120 s) is longer than the dwell (60 s)" in capsys.readouterr().err


@pytest.mark.parametrize("protocol,duration_s", [("seek", 3600.0), ("seek", 7200.0), ("indexing", 3600.0)])
def test_a_duration_is_a_budget_the_run_ends_within(tmp_path, capsys, protocol, duration_s):
    # a user who books the stage for an hour gets a run that ends within it, and no pair short of
    # it: one more pair (as long as the pairs were on average) would not have fitted
    doc = _run(capsys, protocol, "--rate", "10", "--duration", f"{duration_s:g}s", "--seed", "3",
               "--session", str(tmp_path / "s"))
    assert doc["elapsed_s"] <= duration_s
    assert doc["elapsed_s"] + doc["elapsed_s"] / doc["pairs"] > duration_s
