import numpy as np
import pytest

from gyrocompass.core.allan import allan_deviation, estimate_noise_terms, gyrocompass_verdict
from gyrocompass.core.allan.noise_terms import FLICKER_FLOOR_FACTOR
from gyrocompass.core.conventions import deg_h_rth_to_deg_s_rts, deg_rth_to_deg_rts


def _terms(y, fs):
    r = allan_deviation(y, fs_hz=fs)
    d = r["oadev"]
    return r, estimate_noise_terms(r.taus_s, d.value, d.ci_low, d.ci_high, d.edf)


def test_flicker_factor_is_0664():
    assert FLICKER_FLOOR_FACTOR == pytest.approx(0.6643, abs=1e-4)


def test_white_plus_random_walk_terms_recovered_in_named_units():
    rng = np.random.default_rng(3)
    fs, n = 100.0, 2_000_000
    arw_deg_rth, rrw_deg_h_rth = 0.5, 5.0
    white = rng.normal(size=n) * deg_rth_to_deg_rts(arw_deg_rth) * np.sqrt(fs)
    walk = np.cumsum(rng.normal(size=n)) * deg_h_rth_to_deg_s_rts(rrw_deg_h_rth) / np.sqrt(fs)
    _, t = _terms(white + walk, fs)
    assert t.readoff["arw_deg_rth"].value == pytest.approx(arw_deg_rth, rel=0.05)
    lo, hi = t.fit["arw_deg_rth"].low, t.fit["arw_deg_rth"].high
    assert lo <= arw_deg_rth <= hi
    assert t.fit["rrw_deg_h_rth"].low <= rrw_deg_h_rth <= t.fit["rrw_deg_h_rth"].high
    # the read-off ARW is taken where the slope is -1/2 and its tau is reported
    assert t.readoff["arw_deg_rth"].tau_s < 100.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bias_instability_of_a_known_flicker_spectrum(seed):
    # Flicker rate noise made in the frequency domain with a one-sided PSD h / f: its Allan
    # variance is 2 ln2 h (NIST SP 1065, table 3; Barnes et al. 1971), and IEEE Std 952 defines
    # the bias instability B by that floor = 0.6643 B, so B = sqrt(2 ln2 h) / 0.6643.  The truth
    # comes from the spectrum, not from the package's read-off.
    fs, n, h = 10.0, 2**21, 1.5e-7  # h in (deg/s)^2
    rng = np.random.default_rng(seed)
    f = np.fft.rfftfreq(n, 1 / fs)
    psd = np.zeros_like(f)
    psd[1:] = h / f[1:]
    y = np.fft.irfft(np.fft.rfft(rng.normal(size=n)) * np.sqrt(psd * fs / 2), n)
    y += rng.normal(size=n) * 0.003  # white rate noise, so the curve falls to the floor first
    b_true_deg_h = np.sqrt(2 * np.log(2) * h) / 0.6643 * 3600
    r, t = _terms(y, fs)
    assert t.fit["bias_instability_deg_h"].value == pytest.approx(b_true_deg_h, rel=0.1)
    # the read-off takes the curve's lowest point: on a flat floor, the lowest of noisy points,
    # which lies below the truth (by up to 40 % in these records), never far above it
    assert 0.5 * b_true_deg_h < t.readoff["bias_instability_deg_h"].value < 1.05 * b_true_deg_h


def test_verdict_for_paper_grade_and_poor_sensors():
    taus = np.logspace(0, 4, 17)
    # a gyro like the SCC1300-D02: 3.4e-4 deg/s at 1000 s (paper, section 3.1)
    good = np.sqrt((0.002 / np.sqrt(taus)) ** 2 + (2.9e-4) ** 2 + (5e-6 * np.sqrt(taus / 3)) ** 2)
    v = gyrocompass_verdict(taus, good, latitude_deg=61.449)
    assert v.can_gyrocompass
    assert 1.0 < v.heading_two_sigma_deg < 10.0  # the paper reached 4 deg 2-sigma in 8 h
    bad = np.sqrt((0.05 / np.sqrt(taus)) ** 2 + (5e-3) ** 2)
    v2 = gyrocompass_verdict(taus, bad, latitude_deg=61.449)
    assert not v2.can_gyrocompass and v2.status == "cannot" and v2.tenth_tau_s is None
    assert "needs at most" in v2.reason and v2.heading_two_sigma_deg is None
    with pytest.raises(ValueError, match="latitude"):
        gyrocompass_verdict(taus, good, latitude_deg=90.0)


def test_a_curve_still_falling_above_the_line_is_inconclusive_with_the_record_that_decides():
    # white noise only, 0.02 / sqrt(tau) deg/s, measured to 1000 s of a 8000-s record, its interval
    # +-10 %: at 61.449 N a fifth of the Earth rate is 3.99e-4 deg/s, which the interval's upper
    # end reaches at tau = (1.1 x 0.02 / 3.99e-4)^2 = 3038 s; the record whose longest tau is there
    # is 8000 x 3038 / 1000 s
    taus = np.logspace(0, 3, 10)
    dev = 0.02 / np.sqrt(taus)
    v = gyrocompass_verdict(taus, dev, latitude_deg=61.449, ci_low_deg_s=dev * 0.9, ci_high_deg_s=dev * 1.1,
                            record_s=8000.0)
    line = 0.2 * np.degrees(7.292115e-5) * np.cos(np.radians(61.449))
    assert v.status == "inconclusive" and not v.can_gyrocompass and v.heading_two_sigma_deg is None
    assert v.record_needed_s == pytest.approx(8000.0 * (1.1 * 0.02 / line) ** 2 / 1000.0, rel=1e-6)
    assert "still falls" in v.reason and "upper bound" in v.reason
    # a floor reached whose interval holds the line: inconclusive too, with the longer record
    long_taus = np.logspace(0, 5, 16)
    flat = np.sqrt((0.02 / np.sqrt(long_taus)) ** 2 + (1.05 * line) ** 2)
    flat[-1] = flat[-2] * 1.2  # the curve turns up
    v2 = gyrocompass_verdict(long_taus, flat, latitude_deg=61.449, ci_low_deg_s=flat * 0.8, ci_high_deg_s=flat * 1.2,
                             record_s=8000.0)
    assert v2.status == "inconclusive" and v2.record_needed_s > 8000.0
    # well below the line: can, whether or not the floor is in the record
    assert gyrocompass_verdict(taus, dev / 100, latitude_deg=61.449, ci_low_deg_s=dev / 110,
                               ci_high_deg_s=dev / 90, record_s=8000.0).status == "can"


def test_white_noise_gets_no_gauss_markov_term_and_a_hump_does():
    rng = np.random.default_rng(1)
    fs, n = 100.0, 2_000_000
    white = 0.05 * rng.normal(size=n)
    _, t = _terms(white, fs)
    assert t.model == "five-term" and t.misfit_max < 3.0
    # a Gauss-Markov bias of 0.005 deg/s with a 20-s correlation time on top
    phi = np.exp(-1 / (fs * 20.0))
    from scipy.signal import lfilter

    gm = lfilter([1.0], [1.0, -phi], 0.005 * np.sqrt(1 - phi**2) * rng.normal(size=n))
    _, t2 = _terms(white + gm, fs)
    assert t2.model == "five-term + Gauss-Markov"
    assert t2.fit["gm_bias_sd_deg_s"].value == pytest.approx(0.005, rel=0.3)
    assert 7.0 < t2.fit["gm_bias_tau_s"].value < 60.0


def test_the_coarse_to_fine_scan_finds_the_exhaustive_scans_correlation_time():
    # the six-term fit at every point of the grid against the scan that visits a third of them:
    # on a record with a hump at 20 s and on one with two (5 s and 300 s), which gives the
    # chi-square curve more than one dip
    from scipy.signal import lfilter

    from gyrocompass.core.allan import noise_terms as nt

    rng = np.random.default_rng(3)
    fs, n = 100.0, 2_000_000
    y = 0.05 * rng.normal(size=n)
    records = []
    for taus_s in ((20.0,), (5.0, 300.0)):
        z = y.copy()
        for tau in taus_s:
            phi = np.exp(-1 / (fs * tau))
            z += lfilter([1.0], [1.0, -phi], 0.004 * np.sqrt(1 - phi**2) * rng.normal(size=n))
        records.append(z)
    for z in records:
        r, _ = _terms(z, fs)
        taus, dev, edf = r.taus_s, r["oadev"].value, r["oadev"].edf
        ok = np.isfinite(dev) & (dev > 0)
        taus, dev, edf = taus[ok], dev[ok], edf[ok]
        start = nt._first_fit_index(taus, dev)
        t_fit, v_fit, e_fit = taus[start:], dev[start:] ** 2, edf[start:]
        grid = np.geomspace(t_fit[2], t_fit[-2], 4 * max(1, int(np.log2(t_fit[-2] / t_fit[2]))) + 1)
        every = [(nt._fit(t_fit, v_fit, e_fit, 0.683, gm_tau_s=float(T)), float(T)) for T in grid]
        held = [(f[1], T) for f, T in every if f[0]["gm_bias_sd_deg_s"].value > 0]
        best = nt._scan_gm_tau(t_fit, v_fit, e_fit, 0.683)
        assert best is not None and (best[1], best[4]) == min(held)


def test_a_short_white_record_is_read_off_where_its_deviation_is_best_known():
    # 5 s of white noise at 1 kHz (the emulated lab's characterize run): every tau's slope is near
    # -1/2, and the 1-ms point, 5000 terms, gives the ARW to about 1.2 % (one sigma).  Read off
    # at whichever tau's slope chance put nearest -1/2, it came from a point of a few dozen terms
    # in 7 of these 60 records, up to 18 % off; the truth here is the generator's own sigma.
    fs, n, arw_deg_rth = 1000.0, 5000, 0.0569
    off = []
    for seed in range(60):
        y = np.random.default_rng(seed).normal(size=n) * deg_rth_to_deg_rts(arw_deg_rth) * np.sqrt(fs)
        _, t = _terms(y, fs)
        ro = t.readoff["arw_deg_rth"]
        if abs(ro.value / arw_deg_rth - 1.0) > 0.05:  # over 4 sigma of the 1-ms point
            off.append((seed, ro.value, ro.tau_s))
    assert not off, off
