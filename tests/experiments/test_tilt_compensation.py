"""The rotation axis' tilt, recorded in every session and compensated (issue 12).

The reference is geometry, not the package's formula: a sensing axis whose rotation axis leans
by ``t`` toward heading ``A`` dips when it points there, so at heading ``h`` it senses the vertical
Earth rate through the elevation ``-t cos(h - A)``, a sinusoid of the same period as eq. 2's
``Omega_e cos(lat) cos h``; their sum is one cosine whose phase is
``atan(k sin A / (1 - k cos A))`` with ``k = tan(lat) t``, so a tilt toward east (A = 90) puts
the heading ``atan(tan(lat) t)`` east of the truth.  A g-sensitivity ``k_g`` (per g of specific
force along the axis, which reads ``+sin e``) adds ``k_g sin e`` on the same sinusoid, so a
compensation that believes ``k_g = 0`` leaves ``k_g t / (Omega_e cos lat)`` of it.  The
simulator's vectors themselves are checked from first principles in ``test_tilt_geometry.py``.

Runs with and without the compensation see the same simulated measurements (the same seeds), so
each claim is a mean over 200 runs, against its own standard error: the uncompensated bias is 7
standard errors from zero, the residual of the mis-known g-sensitivity 7 too.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from gyrocompass.campaigns.runs import make_specs, run_chunk
from gyrocompass.cli.configs import experiment_config, sim_rig_config
from gyrocompass.cli.main import main

LAT = 61.449
TILT_DEG = 0.5
RUNS = 200
# WGS84's rotation rate, deg/s, written out (not the package's constant)
OMEGA_DEG_S = 7.292115e-5 * 180.0 / math.pi


def _errors(*, compensate: bool, g_sens_true: float = 0.0, estimator: str = "best") -> np.ndarray:
    rig = sim_rig_config("sim", sensor="scc1300-d02", rate_hz=None, latitude_deg=LAT, seed=0, heading_of_zero_deg=0.0)
    rig = replace(rig, truth=replace(rig.truth, stage_tilt_deg=TILT_DEG, stage_tilt_azimuth_deg=90.0),
                  sensor=rig.sensor.with_changes(g_sensitivity_deg_s_per_g=g_sens_true))
    values = {"dwell_s": 300.0, "settle_s": 10.0, "duration_s": 8 * 3600.0, "estimator": estimator,
              "tilt_compensation": compensate,
              # the estimators' sensor file: without the g-sensitivity (the user does not know it)
              "sensor": rig.sensor.with_changes(g_sensitivity_deg_s_per_g=0.0)}
    config = experiment_config("seek", rig, values, {})
    results = run_chunk(make_specs("seek", config, rig, RUNS, root_seed=11))
    for r in results:  # every run recorded the tilt from its dwells' accelerometer means
        tilt = r.finals[estimator]["tilt"]
        assert abs(tilt["tilt_deg"] - TILT_DEG) < 3 * tilt["tilt_two_sigma_deg"] / 2 + 1e-4, tilt
        assert tilt["compensated"] is compensate
    return np.array([r.finals[estimator]["error_deg"] for r in results])


def _within(errors: np.ndarray, expected_deg: float) -> bool:
    se = errors.std(ddof=1) / math.sqrt(errors.size)
    return abs(errors.mean() - expected_deg) < 3 * se


@pytest.mark.slow
def test_the_tilt_biases_the_heading_as_geometry_says_and_the_compensation_removes_it():
    shift_deg = math.degrees(math.atan(math.tan(math.radians(LAT)) * math.radians(TILT_DEG)))
    off, on = _errors(compensate=False), _errors(compensate=True)
    assert _within(off, shift_deg), (off.mean(), shift_deg)
    assert _within(on, 0.0), on.mean()
    # the same measurements: the compensation moves every run by about the same shift
    assert np.median(on - off) == pytest.approx(-shift_deg, rel=0.05)


@pytest.mark.slow
def test_a_mis_known_g_sensitivity_leaves_its_share_of_the_tilt():
    k_g = 0.004  # deg/s per g in the simulated gyro; the sensor file says 0
    residual_deg = math.degrees(k_g * math.radians(TILT_DEG) / (OMEGA_DEG_S * math.cos(math.radians(LAT))))
    on = _errors(compensate=True, g_sens_true=k_g)
    assert residual_deg > 0.9  # the test can tell it from zero: 7 standard errors
    assert _within(on, residual_deg), (on.mean(), residual_deg)


def test_a_session_records_the_tilt_and_a_replay_reproduces_and_undoes_the_compensation(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text('[rig]\nkind = "sim"\n[truth]\nstage_tilt_deg = 0.4\nstage_tilt_azimuth_deg = 30\n')
    session = str(tmp_path / "s")
    assert main(["run", "seek", "--rig", str(rig), "--rate", "20", "--duration", "2h", "--dwell", "3min",
                 "--true-heading", "100", "--seed", "3", "--session", session, "--json"]) == 0
    live = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    tilt = live["tilt"]
    assert tilt["compensated"] is True and tilt["n_dwells"] == 2 * live["pairs"]
    assert tilt["tilt_deg"] == pytest.approx(0.4, abs=max(tilt["tilt_two_sigma_deg"], 1e-3))
    # it leans toward heading 30, i.e. stage angle 30 - 100 = -70 deg
    assert (tilt["toward_stage_deg"] - 290.0 + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1.0)
    assert tilt["heading_error_bound_deg"] == pytest.approx(math.tan(math.radians(LAT)) * 0.4, rel=0.02)
    # every accelerometer reading is in the segments, three rows each, and a dwell's recorded
    # means are its readings' means
    import pyarrow.parquet as pq

    man = [json.loads(line) for line in (tmp_path / "s" / "manifest.jsonl").read_text().splitlines()]
    step = next(r for r in man if r["type"] == "step" and r["dwells"])
    t = pq.read_table(tmp_path / "s" / "segments" / step["segment"]["name"])
    ch, ph, acc = (t[c].to_numpy() for c in ("channel", "phase", "accel_g"))
    for axis, key in ((2, "accel_x_g"), (3, "accel_y_g"), (4, "accel_z_g")):
        mine = acc[(ch == axis) & (ph == 2)]
        assert mine.size >= 10 * 180 * 0.99  # 10 Hz over the 3-min dwell
        assert step["dwells"][0][key] == pytest.approx(float(np.mean(mine)), abs=1e-15)
    assert np.isnan(acc[ch <= 1]).all()  # the rate and temperature rows leave it empty
    # the dwells' accelerometer means are in the session: a replay gives the live heading to the bit
    assert main(["replay", session, "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["heading_deg"] == live["heading_deg"] and again["tilt"] == tilt
    # without the compensation the same dwells give a heading moved the way geometry says: for a
    # tilt toward heading A the fitted phase moves by atan(k sin A / (1 - k cos A)) (the module
    # notes); that figure is exact for pairs all round the circle, and this short seek's first
    # quarter-turn pairs (best) weigh headings where the tilt's share is larger: within 30 %
    assert main(["replay", session, "--no-tilt-compensation", "--json"]) == 0
    raw = json.loads(capsys.readouterr().out)
    assert raw["tilt"]["compensated"] is False
    k, a = math.tan(math.radians(LAT)) * math.radians(0.4), math.radians(30.0)
    shift_deg = math.degrees(math.atan2(k * math.sin(a), 1.0 - k * math.cos(a)))
    assert (raw["heading_deg"] - live["heading_deg"]) == pytest.approx(shift_deg, rel=0.3)


@pytest.mark.slow
def test_montecarlo_shows_the_tilt_with_the_compensation_off(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text(f'[rig]\nkind = "sim"\n[truth]\nstage_tilt_deg = {TILT_DEG}\nstage_tilt_azimuth_deg = 90\n')
    shift_deg = math.degrees(math.atan(math.tan(math.radians(LAT)) * math.radians(TILT_DEG)))
    biases = {}
    for flag in ("--tilt-compensation", "--no-tilt-compensation"):
        assert main(["montecarlo", "--runs", str(RUNS), "--rig", str(rig), "--workers", "2", flag, "--seed", "3",
                     "--out", str(tmp_path / flag), "--json"]) == 0
        e = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["estimators"]["best"]
        biases[flag] = e["bias_deg"], e["rms_error_deg"] / math.sqrt(RUNS)
    (on, se_on), (off, se_off) = biases["--tilt-compensation"], biases["--no-tilt-compensation"]
    assert abs(on) < 3 * se_on and abs(off - shift_deg) < 3 * se_off, biases
