"""Malformed rig and sensor files: each refused with exit 2 and one line that names the file and
what is wrong, before anything runs."""

from __future__ import annotations

import pytest

from gyrocompass.cli.main import main

GOOD_SENSOR = 'name = "mine"\narw_deg_rth = 0.5\nbias_instability_deg_h = 1.0\n'

RIG_FILES = {
    "typo-in-seed": ('[rig]\nsede = 5\n', "unknown key 'sede' (did you mean 'seed'?)"),
    "latitude-outside-rig": ('latitude = 45.0\n', "lies outside a table"),
    "typo-latitude": ('[rig]\nlatitude = 45.0\n', "unknown key 'latitude' (did you mean 'latitude_deg'?)"),
    "latitude-bool": ('[rig]\nlatitude_deg = true\n', "latitude_deg=True must be a number"),
    "latitude-string": ('[rig]\nlatitude_deg = "45"\n', "latitude_deg='45' must be a number"),
    "latitude-word": ('[rig]\nlatitude_deg = "north"\n', "must be a number"),
    "latitude-91": ('[rig]\nlatitude_deg = 91.0\n', "outside [-90, 90]"),
    "latitude-pole": ('[rig]\nlatitude_deg = 90.0\n', "pole"),
    "latitude-nan": ('[rig]\nlatitude_deg = nan\n', "outside [-90, 90]"),
    "truth-latitude-conflict": ('[rig]\nlatitude_deg = 45.0\n[truth]\nlatitude_deg = 50.0\n', "disagree"),
    "sensor-number": ('[rig]\nsensor = 5\n', "sensor=5 must be a string"),
    "sensor-unknown": ('[rig]\nsensor = "unobtainium"\n', "neither a preset"),
    "seed-float": ('[rig]\nseed = 1.5\n', "seed=1.5 must be a whole number"),
    "seed-negative": ('[rig]\nseed = -3\n', "seed=-3 must be >= 0"),
    "latitude-huge-integer": ("[rig]\nlatitude_deg = " + "9" * 400 + "\n", "latitude"),
    "seed-bool": ('[rig]\nseed = true\n', "must be a whole number"),
    "kind-unknown": ('[rig]\nkind = "velmex"\n', "has no driver"),
    "kind-number": ('[rig]\nkind = 3\n', "has no driver"),
    "unknown-table": ('[rigg]\nseed = 1\n', "unknown table [rigg]"),
    "truth-unknown-key": ('[truth]\nheading = 10.0\n', "unknown key 'heading'"),
    "truth-heading-string": ('[truth]\nheading_of_zero_deg = "east"\n', "must be a number"),
    "truth-heading-inf": ('[truth]\nheading_of_zero_deg = inf\n', "must be finite"),
    "truth-tilt-large": ('[truth]\nstage_tilt_deg = 45.0\n', "within [-10, 10]"),
    "stage-unknown-key": ('[stage]\nspeed = 3.0\n', "did you mean 'speed_deg_s'"),
    "stage-negative-speed": ('[stage]\nspeed_deg_s = -1.0\n', "speed_deg_s=-1.0 deg/s is outside"),
    "stage-step-zero": ('[stage]\nstep_deg = 0.0\n', "step_deg=0.0 deg is outside (0"),
    "stage-sd-string": ('[stage]\nstage_position_sd_deg = "small"\n', "must be a number"),
    "environment-unknown": ('[environment]\nhumidity = 0.4\n', "unknown key 'humidity'"),
    "environment-hot": ('[environment]\nambient_c = 500.0\n', "ambient_c=500.0 degC is outside"),
    "table-is-array": ('[[stage]]\nspeed_deg_s = 1.0\n', "lies outside a table"),
    "not-toml": ('[rig\nseed = 1\n', "not a readable TOML"),
    "binary": (b"\x00\xff\xfe\x00", "not a readable TOML"),
}
# every file above says what the rig is (the kind is never assumed): added where a case has none
for _name, (_text, _match) in list(RIG_FILES.items()):
    if isinstance(_text, str) and "kind" not in _text and _name not in ("not-toml",):
        _text = _text.replace("[rig]\n", '[rig]\nkind = "sim"\n', 1) if "[rig]\n" in _text else _text + '\n[rig]\nkind = "sim"\n'
        RIG_FILES[_name] = (_text, _match)
RIG_FILES.update({
    # a lab's hardware file that lost its contents must not run a simulation
    "empty": ("", "[rig] kind is missing"),
    "no-rig-table": ('[truth]\nheading_of_zero_deg = 10.0\n', "[rig] kind is missing"),
    "rig-without-kind": ('[rig]\nlatitude_deg = 45.0\n', "[rig] kind is missing"),
})


@pytest.mark.parametrize("case", list(RIG_FILES))
def test_a_malformed_rig_file_is_one_line(tmp_path, capsys, case):
    text, match = RIG_FILES[case]
    rig = tmp_path / "rig.toml"
    rig.write_bytes(text if isinstance(text, bytes) else text.encode())
    assert main(["run", "seek", "--rig", str(rig), "--rate", "20", "--duration", "20min", "--dwell", "2min",
                 "--session", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    assert not (tmp_path / "s").exists()


SENSOR_FILES = {
    "missing-bias": ('name = "x"\narw_deg_rth = 0.1\n', "'bias_instability_deg_h' is missing"),
    "missing-arw": ('name = "x"\nbias_instability_deg_h = 1.0\n', "'arw_deg_rth' is missing"),
    "missing-name": ('arw_deg_rth = 0.1\nbias_instability_deg_h = 1.0\n', "'name' is missing"),
    "name-number": ('name = 3\narw_deg_rth = 0.1\nbias_instability_deg_h = 1.0\n', "name=3 must be a string"),
    "arw-negative": (GOOD_SENSOR.replace("0.5", "-1"), "arw_deg_rth=-1"),
    "arw-string": (GOOD_SENSOR.replace("0.5", '"a lot"'), "must be a number"),
    "arw-bool": (GOOD_SENSOR.replace("0.5", "true"), "must be a number"),
    "arw-nan": (GOOD_SENSOR.replace("0.5", "nan"), "outside"),
    "arw-huge": (GOOD_SENSOR.replace("0.5", "1e300"), "outside"),
    "unknown-field": (GOOD_SENSOR + "wobble = 3\n", "unknown field 'wobble'"),
    "near-miss": (GOOD_SENSOR + "bandwith_hz = 3\n", "did you mean 'bandwidth_hz'"),
    "filter-order-fraction": (GOOD_SENSOR + "filter_order = 1.5\n", "filter_order=1.5 must be a whole number"),
    "filter-order-three": (GOOD_SENSOR + "filter_order = 3\n", "filter_order=3"),
    "filter-order-bool": (GOOD_SENSOR + "filter_order = true\n", "must be a whole number"),
    "aliasing": (GOOD_SENSOR + "bandwidth_hz = 600\nsample_rate_hz = 1000\n", "below twice the bandwidth"),
    "rate-zero": (GOOD_SENSOR + "sample_rate_hz = 0\n", "sample_rate_hz=0"),
    "range-negative": (GOOD_SENSOR + "range_deg_s = -5\n", "range_deg_s=-5"),
    "temperature-rate-zero": (GOOD_SENSOR + "temperature_rate_hz = 0\n", "temperature_rate_hz=0"),
    "temp-coeff-string": (GOOD_SENSOR + 'temp_coeff_deg_s_per_c = "1e-3"\n', "must be a number"),
    "temp-coeff-large": (GOOD_SENSOR + "temp_coeff_deg_s_per_c = 5.0\n", "outside"),
    "sources-not-list": (GOOD_SENSOR + 'sources = "datasheet"\n', "must be a list of strings"),
    "sources-numbers": (GOOD_SENSOR + "sources = [1, 2]\n", "must be a list of strings"),
    "description-number": (GOOD_SENSOR + "description = 5\n", "must be a string"),
    "a-table": (GOOD_SENSOR + "[extra]\nx = 1\n", "unknown field 'extra'"),
    "quantization-negative": (GOOD_SENSOR + "quantization_deg_s = -0.05\n", "quantization_deg_s=-0.05"),
    "cross-axis-large": (GOOD_SENSOR + "cross_axis_sensitivity = 0.5\n", "cross_axis_sensitivity=0.5"),
    "gm-tau-zero": (GOOD_SENSOR + "gm_bias_tau_s = 0\n", "gm_bias_tau_s=0"),
    "huge-integer": (GOOD_SENSOR + "rrw_deg_h_rth = " + "9" * 400 + "\n", "is not a number"),
    "not-toml": ("name = \n", "not valid TOML"),
    "binary": (b"\x89PNG\r\n\x1a\n\x00\x00", "cannot be read"),
    "empty": ("", "'name' is missing"),
}


@pytest.mark.parametrize("case", list(SENSOR_FILES))
def test_a_malformed_sensor_file_is_one_line(tmp_path, capsys, case):
    text, match = SENSOR_FILES[case]
    path = tmp_path / "mine.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    assert main(["predict", "--sensor", str(path), "--latitude", "45"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err and str(path) in err, err


def test_saturation_is_counted_warned_about_and_refused_when_total(tmp_path, capsys):
    base = (tmp_path / "s.toml")
    # SCC1300-D02-like noise (RMS 0.056 deg/s) against a range of 0.19 deg/s: a few samples clip
    base.write_text('name = "clipped"\narw_deg_rth = 0.6\nbias_instability_deg_h = 0.7\nbandwidth_hz = 10\n'
                    'sample_rate_hz = 50\nrange_deg_s = 0.19\n')
    assert main(["run", "seek", "--sensor", str(base), "--duration", "20min", "--dwell", "2min",
                 "--session", str(tmp_path / "a"), "--json"]) == 0
    cap = capsys.readouterr()
    import json

    doc = json.loads(cap.out.strip().splitlines()[-1])
    assert doc["flagged_samples"] > 0 and "flagged (saturated or faulty)" in doc["warning"]
    assert "gyrocompass: warning:" in cap.err
    base.write_text(base.read_text().replace("range_deg_s = 0.19", "range_deg_s = 0.02"))
    assert main(["run", "seek", "--sensor", str(base), "--duration", "20min", "--dwell", "2min",
                 "--session", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "samples flagged (saturated or faulty), more than 1 %" in err, err
    # a range that cannot hold the Earth's rate is refused with the file, before anything runs
    base.write_text(base.read_text().replace("range_deg_s = 0.02", "range_deg_s = 0.0001"))
    assert main(["run", "seek", "--sensor", str(base), "--duration", "20min", "--dwell", "2min",
                 "--session", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "range_deg_s=0.0001 deg/s is outside [0.01" in err, err
    assert not (tmp_path / "c").exists()


def test_a_directory_as_rig_is_named_so(tmp_path, capsys):
    assert main(["run", "seek", "--rig", str(tmp_path), "--session", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert "is a directory, not a rig file" in err and len(err.splitlines()) == 1
