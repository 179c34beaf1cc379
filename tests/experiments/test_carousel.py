"""Carouseling: the geometry of a mean taken while turning, both simulators against each other,
and the 2-sigma's honesty on the independent noise generator."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from gyrocompass.core.conventions import RAD_PER_DEG, wrap_deg_180
from gyrocompass.core.estimation.gls import BestEstimator
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.core.estimation.noise_model import NoiseModel, paper_ekf_tuning
from gyrocompass.core.physics.gyro_model import GyroSpec
from gyrocompass.devices.sim.dwell_means import FastSimRig
from gyrocompass.devices.sim.sim_rig import SimRig, SimRigConfig
from gyrocompass.devices.sim.stage import StageSpec
from gyrocompass.devices.sim.world import Truth
from gyrocompass.core.physics.motion import turn_gain as segment_gain
from gyrocompass.experiments.carousel import Carousel, CarouselConfig
from gyrocompass.io.sensor_files import load_sensor
from spectral_noise import flicker_series, temperature_c

EARTH_RATE_DEG_S = 360.0 / 86164.0905  # a sidereal day


def test_a_turning_mean_of_the_earth_rate_is_the_gain_times_the_middle_angle():
    # From vectors: east-north-up, the Earth's rotation (0, cos lat, sin lat) Omega_e, a level
    # sensing axis at heading h (clockwise from north) is (sin h, cos h, 0); turned clockwise from
    # h_a to h_b at a constant rate, the mean of its projection is the integral over the angle
    lat, psi = 38.0, 25.0
    earth = EARTH_RATE_DEG_S * np.array([0.0, math.cos(math.radians(lat)), math.sin(math.radians(lat))])
    for start, span in ((0.0, 45.0), (100.0, 90.0), (-30.0, 170.0), (200.0, -60.0)):
        h = np.radians(psi + start + np.linspace(0.0, span, 20001))
        axis = np.stack([np.sin(h), np.cos(h), np.zeros_like(h)])
        mean = np.trapezoid(earth @ axis, dx=1.0) / (h.size - 1)
        mid = math.radians(psi + start + span / 2)
        want = EARTH_RATE_DEG_S * math.cos(math.radians(lat)) * segment_gain(span) * math.cos(mid)
        assert mean == pytest.approx(want, rel=1e-8, abs=1e-15), (start, span)  # the trapezoid rule: ~2e-9


def test_both_simulators_give_a_turning_mean_alike():
    # noise-free, a tilted stage and a raised, cross-sensitive gyro: the dwell-mean simulator's
    # mean over a turn is the full-rate simulator's mean of its samples
    # (a wide bandwidth: the dwell-mean simulator leaves the sensor's filter out, whose lag of
    # 1 / (2 pi f_c) would shift the full-rate means by the Earth term's slope times it)
    quiet = GyroSpec(name="quiet", arw_deg_rth=1e-9, bias_instability_deg_h=0.0, bandwidth_hz=400.0,
                     sample_rate_hz=1000.0, cross_axis_sensitivity=0.01, scale_factor_error_ppm=3000.0,
                     temperature_noise_c=0.0)
    cfg = SimRigConfig(sensor=quiet, truth=Truth(50.0, 20.0, stage_tilt_deg=0.3, stage_tilt_azimuth_deg=40.0,
                                                 mount_elevation_deg=0.5),
                       stage=StageSpec(speed_deg_s=5.0, stage_position_sd_deg=0.0, settle_amplitude_deg=0.0), seed=3)
    cc = CarouselConfig(latitude_deg=50.0, sensor=quiet, duration_s=1200.0, turn_rate_deg_s=2.0, segment_deg=40.0,
                        tilt_compensation=False)
    means = []
    for rig in (SimRig(cfg), FastSimRig(cfg)):
        exp = Carousel(cc)
        state = exp.initial_state(rig.clock.now_s())
        got = []
        while len(got) < 12:
            out = exp.step(rig, state)
            got += [(d["stage_angle_deg"], d["rate_deg_s"], d["role"]) for d in out.dwells]
        means.append(got)
    (full, fast) = means
    assert [r for *_, r in full] == [r for *_, r in fast] and {"cw", "ccw"} <= {r for *_, r in full}
    np.testing.assert_allclose([a for a, *_ in full], [a for a, *_ in fast], atol=1e-9)
    # the turn adds 0.01 x 2 deg/s - 2 sin(0.5 deg) = 0.0025 deg/s, with its sign; the Earth ~1e-3
    np.testing.assert_allclose([m for _, m, _ in full], [m for _, m, _ in fast], atol=2e-7)


# ---------------------------------------------------------------- on the independent generator
LAT = 45.0
A_DEG_S = EARTH_RATE_DEG_S * math.cos(math.radians(LAT))
SPEC = load_sensor("adis16495")
ARW_DEG_RTS = SPEC.arw_deg_rth / 60.0
B_DEG_S = SPEC.bias_instability_deg_h / 3600.0
RATE, SEGMENT, TRAVEL, SETTLE, DURATION_S = 2.0, 45.0, 360.0, 5, 7200
TEMP_COEFF = 5e-4  # deg/s per degC, not told to the estimator
TURN_BIAS = 0.004  # deg/s the turn adds, its sign the direction's (not told either)
#: With 400 runs, an interval covering 95.45 % holds 370 to 391 of them with probability 0.991;
#: one covering 90 % reaches 370 with probability 0.052, one covering 99 % stays at or below 391
#: with probability 0.021.
RUNS, NEED, MOST = 400, 370, 391


def _carousel_run(rng, told, truth_deg: float) -> tuple[float, float]:
    """A carousel of back-and-forth legs on 1-s samples written here: the Earth's rate at the
    turning axis (the leg's angle at every second, reversing instantly), flicker by spectral
    synthesis, white noise, a turn-on bias, the turn's own bias and a temperature drift; the
    first SETTLE s of each leg left out, the rest cut into whole segments."""
    model = NoiseModel(told)
    tuning = paper_ekf_tuning(model, latitude_rad=LAT * RAD_PER_DEG, dwell_s=SEGMENT / RATE, stage_position_sd_deg=0.0)
    est = BestEstimator(tuning, model=model, stage_position_sd_deg=0.0)
    est.start(0.0, math.pi**2, 0.0)
    flicker = flicker_series(rng, B_DEG_S, 1 << 13)
    bias = float(rng.normal(0.0, 0.05))
    leg_s = int(TRAVEL / RATE)
    per_leg = (leg_s - SETTLE) // int(SEGMENT / RATE)
    seg_s = (leg_s - SETTLE) // per_leg
    legs = np.arange(DURATION_S // leg_s)
    sign = np.where(legs % 2 == 0, 1.0, -1.0)[:, None]  # (legs, 1): the leg's direction
    t = (legs * leg_s)[:, None]
    t0 = t + SETTLE + np.arange(per_leg)[None, :] * seg_s  # (legs, segments): each segment's start
    secs = t0[..., None] + np.arange(seg_s)  # (legs, segments, seconds)
    # the angle at each second's start and end: a sample is the mean over its second
    fine = np.linspace(0.0, 1.0, 9)  # the trapezoid over 2 deg in 8 steps: 2e-6 of the Earth term
    home = np.where(sign > 0, 0.0, TRAVEL)  # (legs, 1): where each leg starts
    ang = home[..., None, None] + sign[..., None, None] * RATE * ((secs - t[..., None])[..., None] + fine)
    earth = np.trapezoid(A_DEG_S * np.cos(np.radians(truth_deg + ang)), fine, axis=-1).mean(axis=-1)
    temp = temperature_c(secs + 0.5).mean(axis=-1)
    summed = np.concatenate(([0.0], np.cumsum(flicker)))
    drift = (summed[t0 + seg_s] - summed[t0]) / seg_s  # the flicker's mean over each segment
    mean = (earth + bias + sign * TURN_BIAS + drift + TEMP_COEFF * (temp - 21.0)
            + ARW_DEG_RTS / math.sqrt(seg_s) * rng.standard_normal(t0.shape))
    mid = home + sign * RATE * (t0 - t + seg_s / 2)
    told_temp = temp + 0.01 * rng.standard_normal(t0.shape)
    for leg in legs:
        for k in range(per_leg):
            a, s0 = float(mid[leg, k]), float(t0[leg, k])
            d = Dwell(s0, s0 + seg_s, a, float(mean[leg, k]), float(told_temp[leg, k]), seg_s, 2 * seg_s)
            est.add_dwell(d, a * RAD_PER_DEG, gain=segment_gain(RATE * seg_s), direction=float(sign[leg, 0]))
    rep = est.estimate()
    return float(wrap_deg_180(math.degrees(rep.heading_rad) - truth_deg)), 2.0 * math.degrees(math.sqrt(rep.var_rad2))


@pytest.mark.slow
@pytest.mark.parametrize("noise_scale", [1.0, 0.7])
def test_the_carousel_is_honest_on_spectral_flicker_with_a_turn_bias_it_is_not_told(noise_scale):
    # the sensor file right, or its noise figures 30 % low; measured: 387 and 381 of 400 inside, the
    # 95th percentile of the error 1.29 and 1.31 deg against a median 2-sigma of 1.35 deg (2 h)
    told = SPEC.with_changes(arw_deg_rth=SPEC.arw_deg_rth * noise_scale,
                             bias_instability_deg_h=SPEC.bias_instability_deg_h * noise_scale)
    rng = np.random.default_rng(int(77 * noise_scale))
    runs = np.array([_carousel_run(rng, told, float(rng.uniform(-180.0, 180.0))) for _ in range(RUNS)])
    inside = int(np.sum(np.abs(runs[:, 0]) <= runs[:, 1]))
    assert NEED <= inside <= MOST, inside
    assert abs(float(np.mean(runs[:, 0]))) < 3 * float(np.std(runs[:, 0])) / math.sqrt(RUNS)  # no bias


def test_a_carousel_runs_from_the_command_line_and_finds_north(tmp_path):
    res = subprocess.run([sys.executable, "-m", "gyrocompass", "run", "carousel", "--sensor", "adis16495",
                          "--latitude", "45", "--true-heading", "30", "--duration", "1h", "--turn-rate", "2", "--rate", "200",
                          "--session", str(tmp_path / "s"), "--json"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    import json

    out = json.loads(res.stdout.strip().splitlines()[-1])
    result = out.get("result", out)
    assert result["protocol"] == "carousel" and result["segments"] > 50
    assert abs(wrap_deg_180(result["heading_deg"] - 30.0)) < 3.0 * result["heading_two_sigma_deg"]


def test_plan_refuses_a_carousel_on_a_stage_that_cannot_be_told_a_speed(tmp_path):
    rig = tmp_path / "zaber.toml"
    rig.write_text('[rig]\nkind = "hardware"\nlatitude_deg = 45.0\n[stage]\ndriver = "zaber"\nport = "/dev/null"\n')
    res = subprocess.run([sys.executable, "-m", "gyrocompass", "plan", "--sensor", "adis16495", "--latitude", "45",
                          "--target-two-sigma", "1", "--rig", str(rig), "--slew-deg-s", "20", "--accel-deg-s2", "40",
                          "--protocol", "carousel"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot turn at a constant rate" in lines[0], res.stderr


def test_a_killed_carousel_resumes_to_the_same_heading_and_samples(tmp_path):
    # SIGKILL in the middle of a leg (the stage turning), then resume: the same heading, every
    # sample once, as the run that was never killed
    import json
    import os
    import signal
    import time

    import pyarrow.parquet as pq

    run = ["run", "carousel", "--rate", "200", "--duration", "40min", "--turn-rate", "2", "--seed", "3"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "gyrocompass", *args, "--json"], capture_output=True, text=True,
                              timeout=300, env=env)

    ref = cli(*run, "--session", str(tmp_path / "ref"))
    assert ref.returncode == 0, ref.stderr
    sess = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", *run, "--session", str(sess)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    deadline = time.time() + 120
    while proc.poll() is None and time.time() < deadline:
        man = sess / "manifest.jsonl"
        if man.exists() and sum(1 for line in man.read_text().splitlines() if '"step"' in line) >= 5:
            break
        time.sleep(0.01)
    killed = proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    res = cli("resume", str(sess))
    assert res.returncode == 0, res.stderr
    got, want = (json.loads(r.stdout.strip().splitlines()[-1]) for r in (res, ref))
    assert killed  # the kill landed mid-run
    assert got["heading_deg"] == want["heading_deg"] and got["segments"] == want["segments"]

    def samples(s):
        rows = [json.loads(line) for line in (s / "manifest.jsonl").read_text().splitlines()]
        tables = [pq.read_table(s / "segments" / r["segment"]["name"]) for r in rows if r["type"] == "step"]
        return np.concatenate([t["time_s"].to_numpy() for t in tables]), np.concatenate(
            [t["rate_deg_s"].to_numpy() for t in tables])

    (t1, y1), (t2, y2) = samples(sess), samples(tmp_path / "ref")
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(y1, y2)
