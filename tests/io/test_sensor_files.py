import numpy as np
import pytest

from conftest import shared_file
from gyrocompass.core.gyro_model import analytic_adev
from gyrocompass.core.errors import InputError
from gyrocompass.io.sensor_files import load_sensor, preset_names


def test_all_presets_load_with_sources():
    names = preset_names()
    for required in ("scc1300-d02", "aist-350", "hg1700", "adis16405", "stim300", "adis16495"):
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


def test_adis16405_preset_lies_inside_the_real_recordings_intervals():
    from gyrocompass.analysis.characterize import characterize_path

    res = characterize_path(shared_file("adis16405_static_100hz.csv.gz"), column="gyro_x_deg_s")
    d = res.allan["oadev"]
    keep = res.allan.taus_s >= 0.5  # below, the sensor's own decimation filter shapes the curve
    model = analytic_adev(load_sensor("adis16405"), res.allan.taus_s[keep])
    assert np.all((d.ci_low[keep] <= model) & (model <= d.ci_high[keep]))
