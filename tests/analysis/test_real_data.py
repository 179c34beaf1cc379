"""The real recordings of ../shared/data (skipped where absent)."""

import pytest

from conftest import shared_file
from gyrocompass.analysis.characterize import characterize_path


@pytest.fixture(scope="module")
def adis():
    return characterize_path(
        shared_file("adis16405_static_100hz.csv.gz"), column="gyro_x_deg_s", latitude_deg=61.449
    )


def test_adis16405_noise_terms_in_the_datasheet_range(adis):
    # data README: angle random walk about 2 deg/sqrt(h), in-run bias stability about 25 deg/h
    arw = adis.noise.readoff["arw_deg_rth"].value
    bi = adis.noise.readoff["bias_instability_deg_h"].value
    assert 1.5 < arw < 3.0
    assert 15.0 < bi < 40.0
    assert not adis.outliers.flagged


def test_adis16405_cannot_gyrocompass_at_tampere(adis):
    v = adis.verdict
    assert not v.can_gyrocompass
    assert v.floor_deg_s > v.observable_rate_deg_s  # its floor lies above the Earth rate itself


def test_mtig_contamination_is_flagged():
    res = characterize_path(shared_file("mtig_static_100hz_contaminated.csv.gz"), taus="decade")
    assert res.outliers.flagged and res.outliers.count > 50
    assert any("contaminated" in w for w in res.warnings)
    assert res.recording.units == "rad/s"
