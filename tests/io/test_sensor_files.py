import numpy as np
import pytest

from conftest import shared_file
from gyrocompass.core.physics.gyro_model import analytic_adev
from gyrocompass.core.errors import InputError
from gyrocompass.io.sensor_files import load_sensor, preset_names


def test_all_presets_load_with_sources():
    names = preset_names()
    for required in ("scc1300-d02", "aist-350", "hg1700", "adis16405", "stim300", "adis16495", "bmi160"):
        assert required in names
    for n in names:
        s = load_sensor(n)
        assert s.sources, n


def test_scc1300_preset_reproduces_the_paper():
    s = load_sensor("scc1300-d02")
    assert s.white_rms_deg_s == pytest.approx(0.06, rel=0.02)  # table 2
    assert analytic_adev(s, 1000.0) == pytest.approx(3.4e-4, rel=0.05)  # section 3.1
    assert s.bias_instability_deg_h < 1.0 and s.quantization_deg_s == 0.05 and s.range_deg_s == 100.0  # data sheet
    # table 2: short-term instability below 3e-4 deg/s, so 1000 s (3.4e-4) is not the floor; the
    # preset reads the curve as still falling there (see the TOML's notes)
    taus = np.logspace(0, 5, 101)
    adev = np.array([analytic_adev(s, t) for t in taus])
    assert adev.min() < 3e-4 and taus[adev.argmin()] > 1000.0


@pytest.mark.parametrize(
    "text,match",
    [
        ('name = "x"\narw_deg_rth = 0.1\n', "bias_instability_deg_h' is missing"),
        ('name = "x"\narw_deg_rth = -1\nbias_instability_deg_h = 1\n', r"arw_deg_rth=-1 deg/sqrt\(h\) is outside"),
        ('name = "x"\narw_deg_rth = 0.1\nbias_instability_deg_h = 1\nwobble = 3\n', "unknown field 'wobble'"),
        ('name = "x"\narw_deg_rth = "a lot"\nbias_instability_deg_h = 1\n', "must be a number"),
        ('name = "x"\narw_deg_rth = 0.1\nbias_instability_deg_h = 1\nbandwidth_hz = 600\nsample_rate_hz = 1000\n', "below twice the bandwidth"),
        # a bandwidth so small the filter had no impulse response (a ZeroDivisionError in predict and run)
        ('name = "x"\narw_deg_rth = 0.1\nbias_instability_deg_h = 1\nbandwidth_hz = 1e-300\nsample_rate_hz = 1000\n',
         "more than 10000 times the bandwidth_hz=1e-300 Hz"),
        ("name = ", "not valid TOML"),
    ],
)
def test_user_files_are_validated_field_by_field(tmp_path, text, match):
    p = tmp_path / "mine.toml"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        load_sensor(str(p))


def test_unknown_sensor():
    with pytest.raises(InputError, match="neither a preset"):
        load_sensor("gyro-of-theseus")


def test_adis16405_preset_predicts_the_held_out_half_of_the_real_recording():
    # the preset was fitted to the first 5,000 s (tools/fit_sensor_preset.py --first-half); the
    # last 5,000 s never entered the fit, so this is an out-of-sample check
    from gyrocompass.core.allan import allan_deviation
    from gyrocompass.io.recordings import open_recording

    rec = open_recording(shared_file("adis16405_static_100hz.csv.gz"), column="gyro_x_deg_s")
    y = rec.source.read(0, rec.n_samples) * rec.to_deg_s
    held_out = allan_deviation(y[y.size // 2:], fs_hz=100.0, confidence=0.95)
    d = held_out["oadev"]
    taus = held_out.taus_s
    model = analytic_adev(load_sensor("adis16405"), taus)
    # below 0.5 s the sensor's own decimation filter shapes the curve (no model term for it)
    short = (taus >= 0.5) & (taus <= 100.0)
    assert short.sum() >= 8
    assert np.all((d.ci_low[short] <= model[short]) & (model[short] <= d.ci_high[short])), \
        np.round(model[short] / d.value[short], 3)
    # above 100 s the second half wanders less than the first: the preset must not promise a
    # better sensor than the held-out half was (never below its 95 % lower bound)
    long = (taus > 100.0) & np.isfinite(d.value)
    assert long.sum() >= 2 and np.all(model[long] >= d.ci_low[long])


def test_the_field_reference_names_every_field_with_its_unit_and_range():
    import dataclasses
    from pathlib import Path

    from gyrocompass.core.physics.gyro_model import _GYRO_LIMITS, GyroSpec

    doc = (Path(__file__).resolve().parents[2] / "docs" / "sensor-files.md").read_text()
    rows = {line.split("|")[1].strip().strip("`"): [c.strip() for c in line.split("|")[2:-1]]
            for line in doc.splitlines() if line.startswith("| `")}
    assert set(rows) == {f.name for f in dataclasses.fields(GyroSpec)}
    for name, lim in _GYRO_LIMITS.items():
        unit, allowed = rows[name][0], rows[name][1]
        assert unit == lim.unit and allowed == f"{'(' if lim.lo_open else '['}{lim.lo:g}, {lim.hi:g}]", name


def test_sensors_list_json(capsys):
    import json

    from gyrocompass.cli.main import main

    assert main(["sensors", "list", "--json"]) == 0
    docs = json.loads(capsys.readouterr().out)
    assert {d["name"] for d in docs} == {"scc1300-d02", "aist-350", "hg1700", "adis16405", "stim300", "adis16495",
                                        "bmi160"}
    assert all(load_sensor(d["name"]).as_dict() == d for d in docs)
