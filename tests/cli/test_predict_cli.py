import json
import math

import numpy as np
import pytest

from gyrocompass.cli.main import main


def test_predict_json_for_the_papers_setup(capsys):
    assert main(["predict", "--sensor", "scc1300-d02", "--latitude", "61.449", "--protocol", "seek",
                 "--dwell", "5min", "--dead-time", "20s", "--duration", "8h", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("times_s", "heading_two_sigma_deg", "cramer_rao_two_sigma_deg", "time_to_two_sigma_s", "optimal_dwell_s", "sources"):
        assert key in doc
    assert set(doc["time_to_two_sigma_s"]) == {"5", "2", "1"}
    assert len(doc["times_s"]) == len(doc["heading_two_sigma_deg"]) == len(doc["cramer_rao_two_sigma_deg"])
    assert 3.0 < doc["heading_two_sigma_deg"][-1] < 5.5


def test_four_position_adds_earth_rate(capsys, tmp_path, saved_figures):
    png = tmp_path / "p.png"
    assert main(["predict", "--latitude", "61.449", "--protocol", "earth-rate", "--duration", "16h", "--json",
                 "--plot", str(png)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["earth_rate_two_sigma_deg_s"]) == len(doc["times_s"])
    # the plot draws the JSON's curves, in hours and degrees, on a log scale
    (fig,) = saved_figures
    (ax,) = fig["axes"]
    assert ax["xlabel"] == "time (h)" and "(deg)" in ax["ylabel"] and ax["yscale"] == "log"
    lines = ax["lines"]
    hours = np.asarray(doc["times_s"]) / 3600
    for key, label in (("heading_two_sigma_deg", "earth-rate estimator 2-sigma"),
                       ("cramer_rao_two_sigma_deg", "Cramer-Rao bound 2-sigma")):
        np.testing.assert_allclose(lines[label][0], hours, rtol=1e-12)
        np.testing.assert_allclose(lines[label][1], doc[key], rtol=1e-12)
    assert png.read_bytes()[:4] == b"\x89PNG"


def _allan_json(tmp_path, capsys, rate_deg_s):
    """A 10-Hz recording of these rates, analysed by ``allan --json``: the JSON file's path."""
    rec = tmp_path / "g.csv"
    with open(rec, "w") as fh:
        fh.write("time_s,rate_deg_s\n")
        fh.writelines(f"{i / 10:.1f},{v:.7f}\n" for i, v in enumerate(rate_deg_s))
    assert main(["allan", str(rec), "--json"]) == 0
    allan_json = tmp_path / "a.json"
    allan_json.write_text(capsys.readouterr().out)
    return allan_json


def test_from_a_recording_to_a_prediction_in_two_commands(tmp_path, capsys):
    # a recording whose noise is known: white rate noise of 0.01 deg/s per sample at 10 Hz
    # (N = 0.01 / sqrt(10) deg/sqrt(s)) and a rate random walk of 2e-6 deg/s per sample
    # (K = 2e-6 sqrt(10) deg/s/sqrt(s)), no quantisation, no temperature
    import math

    from gyrocompass.core.estimation.noise_model import NoiseModel
    from gyrocompass.core.estimation.prediction import predict_accuracy
    from gyrocompass.io.sensor_files import load_sensor

    rng = np.random.default_rng(0)
    y = 0.01 * rng.normal(size=100_000) + np.cumsum(rng.normal(size=100_000)) * 2e-6
    allan_json = _allan_json(tmp_path, capsys, y)
    assert main(["predict", "--allan", str(allan_json), "--latitude", "45", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["sensor"] == "a.json"  # not the default preset's name
    # the bound the generator's own noise allows (no quantisation: the recording's white noise
    # already holds it; the default preset's 0.05 deg/s step counted twice made it 1.8 times wider)
    truth = load_sensor("scc1300-d02").with_changes(
        name="generator", arw_deg_rth=0.01 / math.sqrt(10) * 60, bias_instability_deg_h=0.0,
        rrw_deg_h_rth=2e-6 * math.sqrt(10) * 3600 * 60, quantization_deg_s=0.0, temp_coeff_deg_s_per_c=0.0,
        sample_rate_hz=10.0, bandwidth_hz=5.0)
    ref = predict_accuracy(NoiseModel(truth), latitude_deg=45.0, schedule="two-position", protocol="seek", dwell_s=300.0, dead_time_s=20.0,
                           duration_s=8 * 3600)
    # 100,000 samples fit a ramp and an upper bound on flicker besides the walk: the prediction
    # may be pessimistic, by at most 30 %, and never optimistic by more than 5 %
    ratio = doc["cramer_rao_two_sigma_deg"][-1] / ref.cramer_rao_two_sigma_deg[-1]
    assert 0.95 < ratio < 1.3, ratio
    # --sensor beside --allan lends only its temperature coefficient: the EKF then spends pairs on
    # the bias it explains (the bound, with the temperature known, does not move)
    assert main(["predict", "--allan", str(allan_json), "--sensor", "scc1300-d02", "--latitude", "45", "--json"]) == 0
    warm = json.loads(capsys.readouterr().out)
    assert "temperature coefficient of scc1300-d02" in warm["sensor"]
    assert warm["heading_two_sigma_deg"][-1] > doc["heading_two_sigma_deg"][-1]
    assert warm["cramer_rao_two_sigma_deg"][-1] == pytest.approx(doc["cramer_rao_two_sigma_deg"][-1])


@pytest.mark.parametrize(
    "args,match",
    [
        (["--latitude", "90"], "pole"),
        (["--latitude", "45", "--dwell", "0s"], "must be > 0"),
        (["--latitude", "45", "--dwell", "-1min"], "must be > 0"),
        (["--latitude", "45", "--duration", "2min"], "shorter than one reversal pair"),
        (["--latitude", "45", "--allan", "/nonexistent.json"], "no such file"),
        (["--latitude", "45", "--duration", "5000h"], "takes at most 20000"),
        (["--latitude", "45", "--duration", "10000h"], "longer than a year"),
        (["--latitude", "45", "--stage-position-sd", "1e300"], "must lie within 0..10 deg"),
        (["--latitude", "45", "--plot", "p.txt"], "name the file .png"),
    ],
)
def test_bad_predict_arguments(capsys, args, match):
    assert main(["predict", *args]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1


def test_polar_latitude_warns_in_one_line(capsys):
    assert main(["predict", "--latitude", "85", "--json"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    warnings = [l for l in err if l.startswith("gyrocompass: warning:")]
    assert len(warnings) == 1 and "8.7 %" in warnings[0]
    assert all(l.startswith(("gyrocompass: warning:", "gyrocompass: note:")) for l in err)


def test_what_the_curves_alone_would_mislead_is_said(tmp_path, capsys):
    # the ADIS16405 at Tampere: its paper-EKF recursion claims less than the Cramer-Rao bound
    # early on, its 2-sigma spans the circle at first, and the steady state lies far below 8 h's
    assert main(["predict", "--sensor", "adis16405", "--latitude", "61.449", "--json"]) == 0
    out = capsys.readouterr()
    doc = json.loads(out.out)
    notes = [l for l in out.err.splitlines() if l.startswith("gyrocompass: note:")]
    assert doc["notes"] and len(notes) == len(doc["notes"])
    assert any("below the Cramer-Rao bound" in n for n in doc["notes"])
    assert any("Riccati steady state" in n for n in doc["notes"])
    # no heading 2-sigma of 180 deg or more is printed as if it meant something
    assert all(v is None or v < 180 for v in doc["heading_two_sigma_deg"])
    assert main(["predict", "--sensor", "adis16405", "--latitude", "61.449"]) == 0
    table = capsys.readouterr().out
    assert not any(float(x) >= 180 for line in table.splitlines()[2:14] for x in line.split()[1:2]
                   if x.replace(".", "", 1).isdigit())


def test_an_allan_record_shorter_than_the_pairs_is_said_and_a_nan_tau_refused(tmp_path, capsys):
    """A 30-min record's longest tau (a few hundred s) is shorter than a pair of 5-min dwells: the
    prediction there is the fitted terms' extrapolation, which it now says; a NaN tau in the file
    was taken as it came."""
    rng = np.random.default_rng(1)
    allan_json = _allan_json(tmp_path, capsys, 0.01 * rng.normal(size=18_000))
    assert main(["predict", "--allan", str(allan_json), "--latitude", "45", "--json"]) == 0
    err = capsys.readouterr().err
    assert "longest tau is" in err and "shorter than the pairs' 600 s" in err
    doc = json.loads(allan_json.read_text())
    doc = doc[0] if isinstance(doc, list) else doc
    doc["taus_s"][2] = float("nan")
    allan_json.write_text(json.dumps(doc))
    assert main(["predict", "--allan", str(allan_json), "--latitude", "45"]) == 2
    err = capsys.readouterr().err.strip()
    assert "is not a positive number" in err and len(err.splitlines()) == 1
    # taus fewer than the deviations: each deviation was paired with another tau's, silently
    doc["taus_s"] = doc["taus_s"][3:]
    allan_json.write_text(json.dumps(doc))
    assert main(["predict", "--allan", str(allan_json), "--latitude", "45"]) == 2
    err = capsys.readouterr().err.strip()
    assert "taus_s and oadev, of different lengths" in err and len(err.splitlines()) == 1


def test_a_noiseless_sensor_is_one_line_in_words(tmp_path, capsys):
    """It was numpy's 'Matrix is not positive definite'."""
    s = tmp_path / "zero.toml"
    s.write_text('name = "zero"\narw_deg_rth = 0.0\nbias_instability_deg_h = 0.0\n')
    assert main(["predict", "--sensor", str(s), "--latitude", "45"]) == 2
    err = capsys.readouterr().err.strip()
    assert "a noiseless gyro has no error bound to predict" in err and len(err.splitlines()) == 1


def test_the_seek_is_compared_with_its_own_schedules_bound_and_the_white_noise_limit(capsys):
    assert main(["predict", "--latitude", "61.449", "--duration", "4h", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    t = np.array(doc["times_s"])
    east = np.array(doc["cramer_rao_two_sigma_deg"])
    start = np.array([np.inf if v is None else v for v in doc["quarter_turn_start_cramer_rao_two_sigma_deg"]])
    white = np.array(doc["white_limit_two_sigma_deg"])
    # the limit from first principles: 2 N / (Omega_e cos(lat) sqrt(t)), N = 0.6 deg/sqrt(h) (the
    # paper's gyro), Omega_e from WGS84's sidereal day; the 2-sigma in rad, shown in deg
    a_deg_h = 360.0 / 86164.0905 * 3600.0 * math.cos(math.radians(61.449))
    # (WGS84 states 7.292115e-5 rad/s: the day gives it to 1e-7)
    assert white == pytest.approx(np.degrees(2 * 0.6 / (a_deg_h * np.sqrt(t / 3600.0))), rel=1e-6)
    # no schedule beats the limit; two pairs spent off east cost the start, and less as pairs add
    assert np.all(white < east) and np.all(east <= start * (1 + 1e-9))
    ratio = start / east
    assert ratio[t > 3000][0] > 1.05 and ratio[-1] < 1.03 and np.all(np.diff(ratio[2:]) <= 1e-9)
