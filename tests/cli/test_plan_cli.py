"""``gyrocompass plan``: its white-noise limit and dead time from first principles, a schedule a
white-noise gyro on an ideal stage runs at that limit, the plan file ``run --plan`` runs, and
bad input in one line."""

from __future__ import annotations

import json
import tomllib
import math

import numpy as np
import pytest

from gyrocompass.cli.main import main
from gyrocompass.core.estimation.noise_model import NoiseModel
from gyrocompass.core.estimation.planning import StageMotion, plan_schedules
from gyrocompass.io.sensor_files import load_sensor

EARTH_RATE_DEG_H = 360.0 / 86164.0905 * 3600.0  # WGS84's sidereal day


def _plan(capsys, *args):
    assert main(["plan", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_white_noise_limit_is_the_axis_held_at_east(capsys):
    doc = _plan(capsys, "--latitude", "61.449", "--target-two-sigma", "10", "--top", "3")
    # 2-sigma = 2 N / (A sqrt(T)) with N = 0.6 deg/sqrt(h) (the paper's gyro) and A = Omega_e cos(lat)
    a_deg_h = EARTH_RATE_DEG_H * math.cos(math.radians(61.449))
    t_h = (2 * 0.6 / (a_deg_h * math.radians(10.0))) ** 2  # N / A in sqrt(h), the 2-sigma in rad
    assert doc["white_limit_s"] / 3600 == pytest.approx(t_h, rel=1e-6)
    assert doc["white_limit_s"] / 3600 == pytest.approx(0.915, abs=0.002)  # the 0.92 h
    best = doc["candidates"][0]
    # a schedule is never faster than the limit, and the winner is the fastest shown
    assert best["time_to_target_s"] >= doc["white_limit_s"]
    assert all(best["time_to_target_s"] <= c["time_to_target_s"] for c in doc["candidates"])
    assert len(doc["candidates"]) == 3


def test_the_dead_time_is_the_stages_trapezoid_and_its_ring_down():
    stage = StageMotion(speed_deg_s=20.0, accel_deg_s2=40.0, settle_amplitude_deg=0.01, settle_time_constant_s=0.2,
                        settle_frequency_hz=5.0)
    # the profile integrated in small steps: accelerate at a to v, cruise, brake in time to stop
    dt, x, v, t = 1e-5, 0.0, 0.0, 0.0
    while x < 180.0:
        braking = v * v / (2 * 40.0) >= 180.0 - x
        v = max(v - 40.0 * dt, 0.0) if braking else min(v + 40.0 * dt, 20.0)
        x += v * dt
        t += dt
        if v == 0.0 and braking:
            break
    assert stage.slew_s(180.0) == pytest.approx(t, abs=2e-3)
    # a short turn never reaches the speed: 2 sqrt(turn / a)
    assert stage.slew_s(1.0) == pytest.approx(2 * math.sqrt(1.0 / 40.0))
    # the ring-down 2 pi f amplitude exp(-t / tau) reaches 1 % of the Earth rate at 61.449 deg
    a_rad_s = math.radians(EARTH_RATE_DEG_H / 3600.0) * math.cos(math.radians(61.449))
    ring = 2 * math.pi * 5.0 * math.radians(0.01) * np.exp(-np.arange(0, 5, 1e-4) / 0.2)
    first_below = np.arange(0, 5, 1e-4)[np.argmax(ring < 0.01 * a_rad_s)]
    assert stage.settle_s(a_rad_s) == pytest.approx(first_below, abs=2e-4)


def test_the_planned_dwell_starts_when_the_stage_has_rung_down(tmp_path, capsys):
    # the simulated stage says a move is done only after waiting out its ring-down (five time
    # constants); the plan's settle is what is left after that, so that a run's dwell starts when
    # the ring-down's rate envelope 2 pi f a exp(-t / tau) has fallen to 1 % of the Earth rate,
    # as the plan's dead time says, not a second later
    rig = tmp_path / "rig.toml"
    rig.write_text('[rig]\nkind = "sim"\n[stage]\nspeed_deg_s = 60\naccel_deg_s2 = 80\nsettle_amplitude_deg = 0.02\n'
                   'settle_time_constant_s = 0.25\nsettle_frequency_hz = 4.0\n')
    plan = tmp_path / "plan.toml"
    assert main(["plan", "--rig", str(rig), "--latitude", "61.449", "--target-two-sigma", "10", "--out", str(plan)]) == 0
    planned = tomllib.loads(plan.read_text())["plan"]
    text = plan.read_text().replace(f"duration_s = {planned['duration_s']!r}", "duration_s = 600.0")
    plan.write_text(text.replace(f"dwell_s = {planned['dwell_s']!r}", "dwell_s = 60.0"))
    capsys.readouterr()
    assert main(["--quiet", "run", "seek", "--rig", str(rig), "--plan", str(plan), "--rate", "50",
                 "--session", str(tmp_path / "s")]) == 0
    steps = [json.loads(line) for line in (tmp_path / "s" / "manifest.jsonl").read_text().splitlines()]
    a_rad_s = math.radians(EARTH_RATE_DEG_H / 3600.0) * math.cos(math.radians(61.449))
    ring_s = 0.25 * math.log(2 * math.pi * 4.0 * math.radians(0.02) / (0.01 * a_rad_s))  # envelope at 1 %
    seen = 0
    for st in steps:
        if st.get("type") != "step":
            continue
        for mv, dw in zip(st["moves"], st["dwells"]):
            turn = abs(mv["commanded_deg"] - mv["read_back_before_deg"])
            if turn < 90:
                continue
            # the trapezoid at 60 deg/s and 80 deg/s^2: 0.75 s ramps, then the rest at speed
            slew_s = 2 * 0.75 + (turn - 60 * 0.75) / 60
            # (within a sample at 50 Hz and the plan file's millisecond; the wait it leaves out is 1.25 s)
            assert dw["t_start_s"] - mv["t_start_s"] == pytest.approx(slew_s + ring_s, abs=0.021)
            seen += 1
    assert seen >= 3


def test_a_hardware_stage_settles_the_whole_ring_down(tmp_path, capsys):
    # a stepper's controller (the VXM) says a move is done at its last step: nothing of the
    # ring-down has passed then, and the plan settles all of it (the built-in stage's, 0.01 deg
    # at 5 Hz decaying in 0.2 s, to 1 % of the Earth rate), its dead time the slew and that
    rig = tmp_path / "lab.toml"
    rig.write_text('[rig]\nkind = "hardware"\nlatitude_deg = 45.0\n[stage]\ndriver = "vxm"\nport = "/dev/null"\n')
    doc = _plan(capsys, "--rig", str(rig), "--latitude", "61.449", "--target-two-sigma", "10", "--slew-deg-s", "60",
                "--accel-deg-s2", "80")
    a_rad_s = math.radians(EARTH_RATE_DEG_H / 3600.0) * math.cos(math.radians(61.449))
    ring_s = 0.2 * math.log(2 * math.pi * 5.0 * math.radians(0.01) / (0.01 * a_rad_s))
    best = doc["candidates"][0]
    assert best["settle_s"] == pytest.approx(ring_s, abs=1e-6)
    assert best["dead_time_s"] == pytest.approx(2 * 0.75 + (180 - 45) / 60 + ring_s, abs=1e-6)


def test_verify_runs_the_plan_on_the_rigs_own_stage(tmp_path, capsys):
    # a plan for a fast stage (the VXM at its top speed: 5.7 s a move) is measured on that stage,
    # where its pairs end at the planned time; on the built-in one (11.4 s a move) the 15th pair
    # would end 160 s later, past the budget, and the runs one pair short
    rig = tmp_path / "vxm.toml"
    rig.write_text('[rig]\nkind = "sim"\n[stage]\nspeed_deg_s = 60\naccel_deg_s2 = 80\n')
    doc = _plan(capsys, "--rig", str(rig), "--latitude", "61.449", "--target-two-sigma", "10", "--verify", "20")
    expected = doc["candidates"][0]["time_to_target_s"]
    assert expected - 30 <= doc["verify"]["elapsed_median_s"] <= expected + 20


def test_a_white_noise_gyro_on_an_ideal_stage_plans_at_the_limit():
    spec = load_sensor("scc1300-d02").with_changes(bias_instability_deg_h=0.0, rrw_deg_h_rth=0.0, gm_bias_sd_deg_s=0.0,
                                                    rate_ramp_deg_h2=0.0, temp_coeff_deg_s_per_c=0.0)
    fast = StageMotion(speed_deg_s=1e3, accel_deg_s2=1e4)
    plan = plan_schedules(NoiseModel(spec), fast, latitude_deg=45.0, target_two_sigma_deg=5.0, budget_s=4 * 3600.0,
                     settle_s=0.0)
    best = plan.candidates[0]
    assert best.flicker_factor == pytest.approx(1.0, abs=0.02)
    assert best.dead_time_factor < 1.05  # 0.2 s of slew a dwell
    # the quarter-turn start's two pairs away from east, and a pair's granularity, on top
    assert plan.white_limit_s <= best.time_to_target_s <= 1.25 * plan.white_limit_s


def test_a_flicker_gyro_is_said_to_be_limited_by_it(capsys):
    doc = _plan(capsys, "--sensor", "adis16495", "--latitude", "45", "--target-two-sigma", "1")
    assert doc["white_limit_s"] / 3600 == pytest.approx(0.94, abs=0.01)  # the figure
    best = doc["candidates"][0]
    assert best["flicker_factor"] > 1.15 and best["dwell_s"] < 300  # shorter dwells than the paper's 5 min
    assert best["limited_by"] in ("flicker and random walk", "dead time")


def test_the_plan_file_runs_and_stops_at_its_target(tmp_path, capsys):
    out = tmp_path / "plan.toml"
    assert main(["plan", "--latitude", "61.449", "--target-two-sigma", "10", "--out", str(out)]) == 0
    capsys.readouterr()
    text = out.read_text()
    assert "[plan]" in text and "dwell_s" in text
    assert main(["run", "seek", "--plan", str(out), "--rate", "20", "--session", str(tmp_path / "s"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    header = json.loads((tmp_path / "s" / "manifest.jsonl").read_text().splitlines()[0])
    cfg = header["config"]
    planned = {line.split(" = ")[0]: json.loads(line.split(" = ")[1]) for line in text.splitlines() if " = " in line}
    assert cfg["dwell_s"] == planned["dwell_s"] and cfg["settle_s"] == planned["settle_s"]
    # it stops once its 2-sigma is at the target, well inside the 8-h budget
    assert result["heading_two_sigma_deg"] <= 10.0 and result["elapsed_s"] < 3 * 3600


@pytest.mark.parametrize("args,match", [
    (["--latitude", "61.449", "--target-two-sigma", "0"], "between 0 and 180"),
    (["--latitude", "61.449", "--target-two-sigma", "nan"], "between 0 and 180"),
    (["--latitude", "95", "--target-two-sigma", "1"], "latitude"),
    (["--latitude", "45", "--target-two-sigma", "1", "--budget", "0s"], "must be > 0"),
    (["--latitude", "45", "--target-two-sigma", "1", "--slew-deg-s", "-3"], "slew"),
    (["--latitude", "45", "--target-two-sigma", "1", "--out", "p.json"], "TOML"),
    (["--latitude", "45", "--target-two-sigma", "0.001", "--budget", "1h", "--out", "p.toml"], "lengthen --budget"),
    # the carousel's leg count overflowed: an internal OverflowError
    (["--latitude", "45", "--target-two-sigma", "5", "--protocol", "carousel", "--travel", "1e308"], "180 to 1e+06 deg"),
])
def test_bad_plan_input_is_one_line(tmp_path, capsys, monkeypatch, args, match):
    monkeypatch.chdir(tmp_path)
    assert main(["plan", *args]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1, err
    assert not list(tmp_path.iterdir())


def test_a_hardware_rig_needs_its_stages_speed(tmp_path, capsys):
    rig = tmp_path / "lab.toml"
    rig.write_text('[rig]\nkind = "hardware"\nlatitude_deg = 61.449\n[stage]\ndriver = "vxm"\nport = "/dev/null"\n')
    assert main(["plan", "--latitude", "61.449", "--target-two-sigma", "5", "--rig", str(rig)]) == 2
    assert "--slew-deg-s" in capsys.readouterr().err


@pytest.mark.parametrize("extra,match", [
    (["--dwell", "1min"], "--dwell and --plan"),
    ([], "no such file"),
])
def test_run_plan_refuses_what_contradicts_it(tmp_path, capsys, extra, match):
    plan = tmp_path / "plan.toml" if extra else tmp_path / "missing.toml"
    if extra:
        plan.write_text('[plan]\nprotocol = "seek"\ndwell_s = 60.0\nsettle_s = 2.0\nduration_s = 3600.0\n'
                        'target_two_sigma_deg = 5.0\n')
    assert main(["run", "seek", "--plan", str(plan), *extra, "--session", str(tmp_path / "s")]) == 2
    assert match in capsys.readouterr().err and not (tmp_path / "s").exists()
    assert main(["run", "earth-rate", "--plan", str(plan), "--session", str(tmp_path / "s")]) == 2


@pytest.mark.slow
def test_montecarlo_measures_the_plan_at_its_planned_time(tmp_path, capsys):
    out = tmp_path / "plan.toml"
    assert main(["plan", "--latitude", "61.449", "--target-two-sigma", "10", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["--quiet", "montecarlo", "--runs", "300", "--plan", str(out), "--initial-offset", "random",
                 "--out", str(tmp_path / "mc"), "--json"]) == 0
    best = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["estimators"]["best"]
    # the bound's time to 10 deg is where the default estimator gets to it (measured: 9.6 to 9.9 deg
    # over 200 to 400 runs; the p95 of 300 runs scatters by about 0.55 deg, so 11.5 deg is 3 of
    # those above), and its 2-sigma is honest there: at least 276 of 300 runs inside (a 95.45 %
    # interval fails that with probability 0.003)
    assert best["final_abs_error_p95_deg"] <= 11.5
    assert best["coverage_two_sigma"] * 300 >= 276
    # measured at the planned time: the runs end with the pair the plan counted, neither one before
    # it (two dwells and their moves earlier) nor one after; a little before the planned time, as
    # the plan puts a move before the first dwell (the run starts where the stage is) and gives the
    # quarter-turn start's 90-deg moves the time of 180-deg ones: 19.5 s here
    planned = tomllib.loads(out.read_text())["plan"]
    assert planned["expected_time_s"] - planned["dwell_s"] < best["elapsed_median_s"] <= planned["expected_time_s"] + 20
    # contradicting flags are one line, nothing written
    assert main(["montecarlo", "--runs", "3", "--plan", str(out), "--dwell", "1min", "--out", str(tmp_path / "x")]) == 2
    assert main(["montecarlo", "--runs", "3", "--plan", str(out), "--protocol", "sweep", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


def test_indexing_is_planned_beside_the_seek_at_twice_the_white_noise_time():
    spec = load_sensor("scc1300-d02").with_changes(bias_instability_deg_h=0.0, rrw_deg_h_rth=0.0, gm_bias_sd_deg_s=0.0,
                                                    rate_ramp_deg_h2=0.0, temp_coeff_deg_s_per_c=0.0)
    fast = StageMotion(speed_deg_s=1e3, accel_deg_s2=1e4)
    plan = plan_schedules(NoiseModel(spec), fast, latitude_deg=45.0, target_two_sigma_deg=5.0, budget_s=6 * 3600.0,
                     settle_s=0.0, protocols={"seek": "seek-pairs", "indexing": "spread-pairs"})
    ix = [c for c in plan.candidates if c.protocol == "indexing"]
    assert {c.positions for c in ix} == {4, 8, 16}
    # evenly spread positions average sin^2 to 1/2 whatever the heading: half the information of
    # an axis at east, so twice the time (to a pair's granularity)
    # (short dwells: long ones leave whole cycles, and so the heading, to the pair's granularity)
    assert all(c.off_east_factor == pytest.approx(2.0, rel=0.04) for c in ix if c.dwell_s <= 120)
    assert plan.candidates[0].protocol == "seek"


def test_an_indexing_plan_runs_with_its_positions(tmp_path, capsys):
    plan = tmp_path / "plan.toml"
    plan.write_text('[plan]\nprotocol = "indexing"\npositions = 8\ndwell_s = 120.0\nsettle_s = 2.0\n'
                    'duration_s = 7200.0\ntarget_two_sigma_deg = 0.5\nexpected_time_s = 1800.0\n')
    assert main(["run", "indexing", "--plan", str(plan), "--rate", "20", "--session", str(tmp_path / "s"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    header = json.loads((tmp_path / "s" / "manifest.jsonl").read_text().splitlines()[0])
    assert result["positions"] == 8 and header["config"]["positions"] == 8 and header["config"]["dwell_s"] == 120.0
    # no early stop: it runs for the planned time, with half a pair's slack (dwell and settle) so
    # that the pair ending at the planned time fits its budget, and ends by then
    assert header["config"]["duration_s"] == 1800.0 + 120.0 + 2.0
    assert 1800.0 - 2 * 140.0 <= result["elapsed_s"] <= 1922.0
    assert main(["run", "seek", "--plan", str(plan), "--session", str(tmp_path / "t")]) == 2


def test_a_target_out_of_reach_is_said_in_plain_json_and_one_line(capsys):
    # near the pole the Earth rate all but vanishes: no schedule gets anywhere in 2 h, and the
    # JSON says so with nulls (never NaN or Infinity, which are not JSON)
    assert main(["plan", "--latitude", "89.99", "--target-two-sigma", "1", "--budget", "2h", "--json"]) == 2
    out = capsys.readouterr()
    doc = json.loads(out.out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    assert all(c["time_to_target_s"] is None and c["two_sigma_at_budget_deg"] is None for c in doc["candidates"])
    assert doc["reaches_target"] is False
    errors = [line for line in out.err.splitlines() if "error" in line]
    assert len(errors) == 1 and "no schedule reaches a 2-sigma of 1 deg within the 2 h budget" in errors[0]
    # a target too fine for the budget: the table shows how far each schedule gets, then one line
    assert main(["plan", "--latitude", "61.449", "--target-two-sigma", "0.01", "--budget", "2h"]) == 2
    out = capsys.readouterr()
    assert "not within the budget" in out.out
    assert out.err.strip().startswith("gyrocompass: error: no schedule reaches") and out.err.count("\n") == 1
    assert "the best reaches" in out.err
