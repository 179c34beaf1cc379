"""The real recordings of ../shared/data (skipped where absent)."""

import json

import numpy as np
import pytest

from conftest import shared_file
from gyrocompass.analysis.allan_analysis import characterize_path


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


def test_mtig_intervals_widen_with_tau_as_allantools_greenhall_edf_says():
    # allantools (reference only) gives Greenhall's EDF for white rate noise, which the record's
    # short taus show; at the three longest taus (43, 21 and 9 EDF) our 68 % intervals must be at
    # least 0.8 of its width, and the relative width must never shrink with tau (it once did:
    # flicker phase read from 7 bins, +-5 % at 655 s against +-26 %)
    import allantools
    from scipy.stats import chi2

    res = characterize_path(shared_file("mtig_static_100hz_contaminated.csv.gz"), confidence=0.683)
    d = res.allan["oadev"]
    width = (d.ci_high - d.ci_low) / (2 * d.value)
    assert np.all(np.diff(width) > -0.01 * width[1:]), np.round(width, 3)
    for m, w in list(zip(res.allan.m, width))[-3:]:
        edf = allantools.edf_greenhall(alpha=0, d=2, m=int(m), N=res.recording.n_samples, overlapping=True, modified=False)
        hi, lo = chi2.ppf([0.8415, 0.1585], edf)
        reference = (np.sqrt(edf / lo) - np.sqrt(edf / hi)) / 2
        assert w >= 0.8 * reference, (m, w, reference)


def test_kalibr_yaml_of_the_adis16405_is_its_allan_terms_converted(tmp_path, capsys):
    # Kalibr's gyroscope_noise_density (rad/s/sqrt(Hz)) is the ARW: deg/sqrt(h) x (pi/180) / 60;
    # its gyroscope_random_walk (rad/s^2/sqrt(Hz)) the RRW: deg/h/sqrt(h) x (pi/180) / 216000
    import yaml

    from gyrocompass.cli.main import main

    path = shared_file("adis16405_static_100hz.csv.gz")
    out = tmp_path / "imu.yaml"
    assert main(["allan", str(path), "--column", "gyro_x_deg_s", "--kalibr", str(out), "--json"]) == 0
    capsys.readouterr()
    doc = yaml.safe_load(out.read_text())
    res = characterize_path(path, column="gyro_x_deg_s")
    arw = res.noise.readoff["arw_deg_rth"].value
    fit = res.noise.fit["rrw_deg_h_rth"]
    # the read-off, else the fit's value, or its upper bound where the record shows no such term
    rrw = (res.noise.readoff.get("rrw_deg_h_rth").value if res.noise.readoff.get("rrw_deg_h_rth") else
           fit.high if fit.low <= 0 else fit.value)
    assert doc["gyroscope_noise_density"] == pytest.approx(np.radians(arw) / 60, rel=1e-5)
    assert doc["gyroscope_random_walk"] == pytest.approx(np.radians(rrw) / 216000, rel=1e-5)
    assert doc["update_rate"] == 100 and doc["rostopic"] == "/imu0"
    # all three gyro axes: their mean, as imu_utils' avg-axis
    assert main(["allan", str(path), "--kalibr", str(out), "--json"]) == 0
    axes = json.loads(capsys.readouterr().out)
    mean_arw = np.mean([a["noise"]["readoff"]["arw_deg_rth"]["value"] for a in axes])
    assert yaml.safe_load(out.read_text())["gyroscope_noise_density"] == pytest.approx(np.radians(mean_arw) / 60, rel=1e-5)


def test_mtig_needs_a_gauss_markov_term_and_the_fit_says_how_close_it_is():
    # the five-term model cannot make the MTi-G's hump near 5-50 s (it lay 30 % below the curve
    # there, about 7 interval half-widths); the chi-square test takes the Gauss-Markov term, and
    # the model then lies within 2 half-widths at every tau
    from gyrocompass.core.allan import noise_terms as nt

    res = characterize_path(shared_file("mtig_static_100hz_contaminated.csv.gz"))
    n = res.noise
    assert n.model == "five-term + Gauss-Markov"
    assert 0.5 < n.fit["gm_bias_tau_s"].value < 50 and n.fit["gm_bias_sd_deg_s"].value > 0
    assert n.misfit_max < 2.0
    d = res.allan["oadev"]
    ok = np.isfinite(d.value)
    t, v, e = res.allan.taus_s[ok], (d.value[ok] * res.recording.to_deg_s) ** 2, d.edf[ok]
    start = nt._first_fit_index(t, np.sqrt(v))
    _, _, five_resid, _ = nt._fit(t[start:], v[start:], e[start:], 0.683)
    assert np.abs(five_resid).max() > 5.0  # what the five terms alone leave
    assert res.as_dict()["noise"]["misfit_max_sd"] == pytest.approx(n.misfit_max)
