"""Estimators on synthetic measurements with known truth: unbiased and consistent."""

import math

import numpy as np
import pytest
from scipy import stats

from gyrocompass.core.conventions import RAD_PER_DEG, wrap_rad_pi
from gyrocompass.core.physics.earth import horizontal_earth_rate_rad_s
from gyrocompass.core.estimation import bounds
from gyrocompass.core.estimation.batch import gauss_newton_heading
from gyrocompass.core.estimation.earth_rate_filter import EarthRateKF
from gyrocompass.core.estimation.measurements import Dwell, difference_pair
from gyrocompass.core.estimation.noise_model import FilterTuning, NoiseModel
from gyrocompass.core.estimation.paper_ekf import PaperEKF
from gyrocompass.core.estimation.prediction import predict_accuracy
from gyrocompass.core.estimation.quadrant import fit_sine, four_position_heading
from gyrocompass.io.sensor_files import load_sensor


def nees_band(n_runs, dof=1, p=0.99):
    """Two-sided band of the mean NEES over n runs."""
    lo = stats.chi2.ppf((1 - p) / 2, dof * n_runs) / n_runs
    hi = stats.chi2.ppf(1 - (1 - p) / 2, dof * n_runs) / n_runs
    return lo, hi


def test_difference_pair_is_eq3():
    p = Dwell(0, 300, 10.0, 0.5 + 1e-3, 25.2, 300000, 600)
    m = Dwell(320, 620, 190.0, 0.5 - 1e-3, 25.0, 300000, 600)
    d = difference_pair(p, m)
    assert d.delta_omega_rad_s == pytest.approx(1e-3 * RAD_PER_DEG)
    assert d.delta_temp_c == pytest.approx(0.1)
    assert d.stage_angle_rad == pytest.approx(10.0 * RAD_PER_DEG)
    with pytest.raises(ValueError, match="180 deg apart"):
        difference_pair(p, Dwell(320, 620, 100.0, 0.5, 25.0, 1, 1))


def _tuning(lat_deg, r_rate=(3e-4 * RAD_PER_DEG) ** 2, k_t=5e-4 * RAD_PER_DEG):
    return FilterTuning(
        r_rate_rad2_s2=r_rate, r_temp_c2=(0.1**2) / 1200, q_psi_rad2=2 * (0.005 * RAD_PER_DEG) ** 2,
        q_db_rad2_s2=k_t**2 * 0.01 / 600, theta_c_per_rad_s=(1.0 / k_t) if k_t else None,
        amplitude_rad_s=float(horizontal_earth_rate_rad_s(math.radians(lat_deg))),
    )


def _run_seek(seed, psi_true, lat_deg, steps=40, prior_sd_deg=5.0, seek_east=True, k_t=5e-4 * RAD_PER_DEG):
    rng = np.random.default_rng(seed)
    tun = _tuning(lat_deg, k_t=k_t)
    a = tun.amplitude_rad_s
    psi0_est = psi_true + rng.normal() * prior_sd_deg * RAD_PER_DEG
    ekf = PaperEKF(tun, psi_rad=psi0_est, psi_var_rad2=(prior_sd_deg * RAD_PER_DEG) ** 2)
    psi = psi_true
    for _ in range(steps):
        dT = rng.normal() * 0.05  # the pair's half temperature difference
        db = k_t * dT
        z1 = a * math.cos(psi) + db + rng.normal() * math.sqrt(tun.r_rate_rad2_s2)
        z2 = dT + rng.normal() * math.sqrt(tun.r_temp_c2)
        ekf.update(z1, z2 if k_t else None)
        gamma = (math.pi / 2 - ekf.x[0]) if seek_east else 0.0
        psi += gamma + rng.normal() * math.sqrt(tun.q_psi_rad2)
        ekf.predict(gamma)
    err = float(wrap_rad_pi(ekf.x[0] - psi))
    return err, ekf.P[0, 0]


@pytest.mark.parametrize("psi_deg,lat", [(90.0, 61.449), (-90.0, 61.449), (60.0, 0.5), (120.0, -60.0), (90.0, 88.9),
                                         (-90.0, -88.9), (10.0, 30.0), (170.0, 30.0)])
def test_paper_ekf_is_unbiased_and_consistent(psi_deg, lat):
    errs, vars_ = zip(*(_run_seek(s, psi_deg * RAD_PER_DEG, lat) for s in range(200)))
    errs, vars_ = np.array(errs), np.array(vars_)
    nees = np.mean(errs**2 / vars_)
    lo, hi = nees_band(200)
    assert lo < nees < hi, nees
    assert abs(errs.mean()) < 4 * math.sqrt(vars_.mean() / 200)


def test_paper_ekf_without_temperature_sensitivity_reaches_the_white_limit():
    # no temperature row: delta_b is not a state anything observes, so it must not floor psi
    errs, vars_ = zip(*(_run_seek(s, math.pi / 2, 61.449, k_t=0.0) for s in range(200)))
    errs, vars_ = np.array(errs), np.array(vars_)
    lo, hi = nees_band(200)
    assert lo < np.mean(errs**2 / vars_) < hi
    tun = _tuning(61.449, k_t=0.0)
    white_limit = tun.r_rate_rad2_s2 / (tun.amplitude_rad_s**2 * 40)
    assert np.mean(vars_) == pytest.approx(white_limit, rel=0.1)


@pytest.mark.parametrize("psi_deg,lat", [(5.0, 61.449), (175.0, 61.449), (-5.0, 0.3), (178.0, -88.9)])
def test_paper_ekf_held_near_north_or_south_stays_consistent(psi_deg, lat):
    # No seeking: the axis stays where eq. (6) is nearly singular, and cos(psi) cannot tell +psi
    # from -psi.  The claim: the 2-sigma still holds the truth 95 % of the time.  1000 runs, at
    # least 925 inside: a 95.45 % interval passes with probability 0.99999, one that covers 90 %
    # with probability 0.004, 85 % never (binomial).  (Measured: 93.7-95.9 % inside, the NEES
    # 0.98-1.18, the equator case the most overconfident.)
    runs = [_run_seek(s, psi_deg * RAD_PER_DEG, lat, steps=30, seek_east=False) for s in range(1000)]
    errs, vars_ = np.array(runs).T
    assert np.sum(np.abs(errs) <= 2 * np.sqrt(vars_)) >= 925, np.mean(np.abs(errs) <= 2 * np.sqrt(vars_))


@pytest.mark.parametrize("psi_deg", [0.0, 180.0])
def test_paper_ekf_at_north_or_south_does_not_crash(psi_deg):
    # at psi = 0 the Jacobian is singular (section 4.2): no heading information, no failure
    tun = _tuning(61.449)
    ekf = PaperEKF(tun, psi_rad=psi_deg * RAD_PER_DEG, psi_var_rad2=1e-6)
    for _ in range(20):
        ekf.update(tun.amplitude_rad_s * math.cos(psi_deg * RAD_PER_DEG), 0.0)
        ekf.predict(0.0)
    assert np.all(np.linalg.eigvalsh(ekf.P) > 0)
    assert ekf.P[0, 0] >= 1e-6  # it learnt nothing about the heading, and says so
    with pytest.raises(ValueError, match="no solution"):
        H = ekf.jacobian(0.0)
        bounds.riccati_steady_state(H, np.diag([tun.q_psi_rad2, tun.q_db_rad2_s2]), np.diag([tun.r_rate_rad2_s2, tun.r_temp_c2]))


@pytest.mark.parametrize("psi0_deg", [0.0, 90.0, -90.0, 179.0, 33.0])
def test_sine_fit_resolves_the_quadrant_consistently(psi0_deg):
    lat = 61.449
    a = float(horizontal_earth_rate_rad_s(math.radians(lat)))
    theta = np.radians(np.arange(0, 360, 10.0))
    sigma = 0.3 * a
    errs, vars_, amps = [], [], []
    for seed in range(300):
        rng = np.random.default_rng(seed)
        z = a * np.cos(math.radians(psi0_deg) + theta) + 0.01 + rng.normal(size=theta.size) * sigma
        f = fit_sine(theta, z, sigma_rad_s=sigma)
        errs.append(float(wrap_rad_pi(f.psi0_rad - math.radians(psi0_deg))))
        vars_.append(f.psi0_var_rad2)
        amps.append(f.amplitude_rad_s)
    errs = np.array(errs)
    lo, hi = nees_band(300)
    assert lo < np.mean(errs**2 / np.array(vars_)) < hi
    assert np.max(np.abs(errs)) < math.radians(45)  # never the wrong quadrant
    assert np.mean(amps) == pytest.approx(a, rel=0.02)  # the fit measures the observable Earth rate


def test_degenerate_fits_say_what_is_missing():
    with pytest.raises(ValueError, match="at least 3 positions"):
        fit_sine([0.0], [1.0])
    with pytest.raises(ValueError, match="all positions the same"):
        fit_sine([0.3, 0.3, 0.3, 0.3], [1.0, 1.1, 0.9, 1.0])
    with pytest.raises(ValueError, match="no heading information"):
        gauss_newton_heading([0.0, math.pi], [1.0, -1.0], amplitude_rad_s=1.0, sigma_rad_s=0.1, psi0_rad=0.0)
    with pytest.raises(ValueError, match="amplitude"):
        four_position_heading(1, 0, -1, 0, sigma_rad_s=0.1, amplitude_rad_s=0.0)


def test_four_position_and_gauss_newton_consistent():
    a = 1.0
    rng = np.random.default_rng(1)
    psi0 = math.radians(-120.0)
    sig = 0.05
    e4, v4, eg, vg = [], [], [], []
    th = np.radians([0, 90, 180, 270, 45, 135, 225, 315])
    for _ in range(400):
        z = a * np.cos(psi0 + np.radians([0, 90, 180, 270])) + 0.3 + rng.normal(size=4) * sig
        p, v = four_position_heading(*z, sigma_rad_s=sig, amplitude_rad_s=a)
        e4.append(float(wrap_rad_pi(p - psi0)))
        v4.append(v)
        zz = a * np.cos(psi0 + th) + rng.normal(size=th.size) * sig
        est = gauss_newton_heading(th, zz, amplitude_rad_s=a, sigma_rad_s=sig, psi0_rad=psi0 + 0.2)
        eg.append(float(wrap_rad_pi(est.psi_rad - psi0)))
        vg.append(est.var_rad2)
    lo, hi = nees_band(400)
    assert lo < np.mean(np.square(e4) / v4) < hi
    assert lo < np.mean(np.square(eg) / vg) < hi


def test_earth_rate_filter_consistent():
    w_true = 1.997e-3 * RAD_PER_DEG
    r, q = (1e-4 * RAD_PER_DEG) ** 2, (3e-5 * RAD_PER_DEG) ** 2
    errs, vars_ = [], []
    for seed in range(200):
        rng = np.random.default_rng(seed)
        kf = EarthRateKF(r, q, w0_var_rad2_s2=(1e-2 * RAD_PER_DEG) ** 2, b0_var_rad2_s2=1.0)
        b = rng.normal() * 0.5
        for k in range(96):
            if k:
                b += rng.normal() * math.sqrt(q)
            psi = (k % 4) * math.pi / 2
            kf.update(w_true * math.cos(psi) + b + rng.normal() * math.sqrt(r), psi)
        errs.append(kf.earth_rate_rad_s - w_true)
        vars_.append(kf.P[0, 0])
    lo, hi = nees_band(200)
    assert lo < np.mean(np.square(errs) / vars_) < hi


def test_riccati_matches_the_long_run_of_the_ekf_equations():
    tun = _tuning(61.449)
    H = np.array([[-tun.amplitude_rad_s, 1.0], [0.0, tun.theta_c_per_rad_s]])
    Q = np.diag([1e-6, tun.q_db_rad2_s2])
    R = np.diag([tun.r_rate_rad2_s2, tun.r_temp_c2])
    _, P = bounds.riccati_steady_state(H, Q, R)
    seq = bounds.ekf_covariance_sequence(np.eye(2), H, Q, R, 5000)
    np.testing.assert_allclose(seq[-1], P, rtol=1e-6)


def test_cramer_rao_below_estimators_and_white_limit():
    spec = load_sensor("scc1300-d02")
    model = NoiseModel(spec)
    sched = bounds.two_position_schedule(300.0, 20.0, 8 * 3600)
    a = float(horizontal_earth_rate_rad_s(math.radians(61.449)))
    crb = bounds.cramer_rao_sequence(model, sched, psi0_rad=math.pi / 2, amplitude_rad_s=a)
    assert np.all(np.diff(crb[np.isfinite(crb)]) <= 1e-18)  # more data never hurts
    white = NoiseModel(spec.with_changes(bias_instability_deg_h=0.0, rrw_deg_h_rth=0.0, quantization_deg_s=0.0))
    crb_w = bounds.cramer_rao_sequence(white, sched, psi0_rad=math.pi / 2, amplitude_rad_s=a)
    assert crb[-1] > crb_w[-1]
    # white noise only: the bound must be the variance an efficient estimator reaches.  Draw the
    # dwell means (white noise averages to N / sqrt(T)), solve each run for heading and bias by
    # nonlinear least squares, and compare the spread over 4000 runs with the bound (chi-square,
    # 99 %: +-5.8 %).  No formula of the package is used for the reference.
    from scipy.optimize import least_squares

    n = sched.starts_s.size
    theta = sched.angles_rad
    sd = spec.arw_deg_rts * RAD_PER_DEG / math.sqrt(300.0)
    rng = np.random.default_rng(7)
    errs = []
    for _ in range(4000):
        z = a * np.cos(math.pi / 2 + theta) + 0.01 + sd * rng.standard_normal(n)
        fit = least_squares(lambda p: a * np.cos(p[0] + theta) + p[1] - z, [math.pi / 2 + 0.01, 0.0])
        errs.append(fit.x[0] - math.pi / 2)
    var = np.var(errs, ddof=1)
    lo, hi = stats.chi2.ppf([0.005, 0.995], len(errs) - 1) / (len(errs) - 1)
    assert lo < var / crb_w[-1] < hi, var / crb_w[-1]


def test_a_schedules_bound_is_the_same_asked_again_after_another_sensor_and_white_is_closed_form():
    # a planner asks for one schedule's times at several sets of angles and hands the bound the
    # factor it made for the first (``factor=``): the same bound as made afresh; asking again, or
    # for another sensor in between, changes nothing
    sched = bounds.two_position_schedule(300.0, 20.0, 2 * 3600)
    a = float(horizontal_earth_rate_rad_s(math.radians(61.449)))
    paper, adis = NoiseModel(load_sensor("scc1300-d02")), NoiseModel(load_sensor("adis16495"))
    first = bounds.cramer_rao_sequence(paper, sched, psi0_rad=math.pi / 2, amplitude_rad_s=a)
    other = bounds.cramer_rao_sequence(adis, sched, psi0_rad=math.pi / 2, amplitude_rad_s=a)
    again = bounds.cramer_rao_sequence(paper, sched, psi0_rad=math.pi / 2, amplitude_rad_s=a)
    np.testing.assert_array_equal(again, first)
    assert other[-1] < 0.5 * first[-1]  # a quieter gyro
    quarter = bounds.with_quarter_turn_start(sched)
    given = bounds.dwell_mean_factor(paper, sched.starts_s, sched.durations_s)
    np.testing.assert_array_equal(
        bounds.cramer_rao_sequence(paper, quarter, psi0_rad=math.pi / 2, amplitude_rad_s=a, factor=given),
        bounds.cramer_rao_sequence(paper, quarter, psi0_rad=math.pi / 2, amplitude_rad_s=a))
    # white noise alone (no correlated term: the means are independent): with the pairs at east
    # and west the bias column is orthogonal to the heading's once a pair is complete, so after k
    # pairs the bound is sigma^2 / (A^2 2k), sigma^2 = N^2 / T the variance of one mean
    spec = load_sensor("scc1300-d02").with_changes(bias_instability_deg_h=0.0, rrw_deg_h_rth=0.0, quantization_deg_s=0.0)
    white = NoiseModel(spec)
    assert not white.correlated and paper.correlated
    crb = bounds.cramer_rao_sequence(white, sched, psi0_rad=math.pi / 2, amplitude_rad_s=a)
    sigma2 = (spec.arw_deg_rth / 60.0 * RAD_PER_DEG) ** 2 / 300.0
    k = np.arange(1, sched.starts_s.size // 2 + 1)
    np.testing.assert_allclose(crb[1::2], sigma2 / (a * a * 2 * k), rtol=1e-9)
    # and the variances alone are the full covariance's diagonal
    cov = paper.dwell_mean_covariance_rad2_s2(sched.starts_s, sched.durations_s)
    np.testing.assert_array_equal(paper.dwell_mean_variances_rad2_s2(sched.starts_s, sched.durations_s), np.diag(cov))


def test_optimal_dwell_closed_form():
    spec = load_sensor("scc1300-d02").with_changes(rrw_deg_h_rth=0.0, quantization_deg_s=0.0, bandwidth_hz=400.0)
    model = NoiseModel(spec)
    numeric = bounds.optimal_dwell_s(model, dead_time_s=20.0, duration_s=8 * 3600)
    closed = bounds.optimal_dwell_white_flicker_s(spec.arw_deg_rts, spec.flicker_floor_deg_s, 20.0)
    assert numeric == pytest.approx(closed, rel=0.15)  # the generated flicker is not exactly flat


def test_prediction_for_the_papers_setup():
    model = NoiseModel(load_sensor("scc1300-d02"))
    p = predict_accuracy(model, latitude_deg=61.449, schedule="two-position", protocol="seek", dwell_s=300, dead_time_s=20,
                         duration_s=8 * 3600)
    # the paper measured 4.03 deg 2-sigma after 8 h, including 2 h turning in from 90 deg off east
    assert 3.0 < p.heading_two_sigma_deg[-1] < 5.5
    assert p.cramer_rao_two_sigma_deg[-1] <= p.heading_two_sigma_deg[-1] * 1.02
    e = predict_accuracy(model, latitude_deg=61.449, schedule="four-position", protocol="earth-rate", dwell_s=300, dead_time_s=20,
                         duration_s=16 * 3600)
    # paper, fig. 5: 2-sigma 1.932e-4 deg/s after 16 h
    assert 0.3 < e.earth_rate_two_sigma_deg_s[-1] / 1.932e-4 < 3.0


def test_the_allan_form_counts_the_pairs_done():
    # sigma_A / (A sqrt(2K)): after the first pair K = 1, after the fourth K = 4, so the curve
    # falls as 1/sqrt(K) from the first entry on (it was once a pair behind: two equal entries)
    model = NoiseModel(load_sensor("scc1300-d02"))
    p = predict_accuracy(model, latitude_deg=61.449, schedule="two-position", protocol="seek", dwell_s=300, dead_time_s=20, duration_s=3600)
    a = float(horizontal_earth_rate_rad_s(math.radians(61.449)))
    first = 2 * math.degrees(math.sqrt(model.avar_rad2_s2(300.0)) / (a * math.sqrt(2)))
    assert p.allan_two_sigma_deg[0] == pytest.approx(first, rel=1e-9)
    np.testing.assert_allclose(np.array(p.allan_two_sigma_deg[:4]) * np.sqrt([1, 2, 3, 4]), first, rtol=1e-9)


def test_prediction_without_temperature_sensitivity_stays_near_the_bound():
    model = NoiseModel(load_sensor("adis16495"))  # no temperature coefficient in its preset
    assert model.spec.temp_coeff_deg_s_per_c == 0.0
    for dwell_s in (44.0, 300.0):
        p = predict_accuracy(model, latitude_deg=61.449, schedule="two-position", protocol="seek", dwell_s=dwell_s, dead_time_s=20,
                             duration_s=2 * 3600)
        assert p.cramer_rao_two_sigma_deg[-1] <= p.heading_two_sigma_deg[-1] < 1.2 * p.cramer_rao_two_sigma_deg[-1]
        assert p.steady_state_two_sigma_deg is not None


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(latitude_deg=90.0), "pole"),
        (dict(dwell_s=0.0), "dwell_s=0.0 must be > 0"),
        (dict(dwell_s=-5.0), "dwell_s=-5.0"),
        (dict(duration_s=100.0), "shorter than one reversal pair"),
        (dict(schedule="spin"), "unknown"),
    ],
)
def test_degenerate_predictions(kwargs, match):
    args = dict(latitude_deg=61.449, schedule="two-position", protocol="seek", dwell_s=300.0, dead_time_s=20.0, duration_s=8 * 3600)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        predict_accuracy(NoiseModel(load_sensor("scc1300-d02")), **args)


def test_seek_refit_removes_the_temperature_explained_bias_change():
    from gyrocompass.core.estimation.batch import BatchGNEstimator
    from gyrocompass.core.estimation.heading import HeadingReport
    from gyrocompass.core.estimation.measurements import DifferencedRate
    from gyrocompass.experiments.seek import seek_summary

    tun = _tuning(61.449, r_rate=(5e-5 * RAD_PER_DEG) ** 2)  # quiet, so the bias stands out
    a = tun.amplitude_rad_s
    k_t = 1.0 / tun.theta_c_per_rad_s
    rng = np.random.default_rng(3)
    psi0 = math.radians(30.0)
    ang = math.radians(60.0) + np.radians(rng.normal(size=40) * 3.0)  # the seek holds the axis near east
    dT = np.full(ang.size, 0.2)  # a steady warm-up: every pair half 0.2 degC warmer
    z = a * np.cos(ang + psi0) + k_t * dT + rng.normal(size=ang.size) * math.sqrt(tun.r_rate_rad2_s2)

    def refit(temps):
        est = BatchGNEstimator(tun)
        est.start(psi0, 1.0, 0.0)
        for th, zi, t in zip(ang, z, temps):
            est.update(DifferencedRate(0.0, float(th), float(zi), t, 1, 1, 1))
        r = est.estimate()
        return math.degrees(r.heading_rad), 2 * math.degrees(math.sqrt(r.var_rad2))

    h, two_sigma = refit(list(dT))
    assert abs(h - 30.0) < two_sigma
    blind, _ = refit([math.nan] * ang.size)  # without the temperatures
    assert abs(blind - 30.0) > 2.0  # k_T 0.2 degC / A: about 2.9 deg
    deg = math.radians
    ekf = HeadingReport(deg(30.0), deg(1.0) ** 2)
    close, far = HeadingReport(deg(30.5), deg(1.0) ** 2), HeadingReport(deg(28.0), deg(1.0) ** 2)
    ok = seek_summary(("paper-ekf", ekf), ekf, close, [], 1)
    assert ok["warning"] is None and ok["heading_deg"] == pytest.approx(30.0)
    off = seek_summary(("batch-gn", far), ekf, far, [], 1)
    assert off["warning"] is None and off["heading_deg"] == pytest.approx(28.0) and off["ekf_heading_deg"] == pytest.approx(30.0)
    assert seek_summary(("paper-ekf", ekf), ekf, far, [], 1)["warning"] is not None


def test_nis_test_passes_a_consistent_filter_and_flags_an_inconsistent_one():
    from gyrocompass.core.estimation.consistency import nis_test

    rng = np.random.default_rng(11)
    for dof in (1, 2):
        runs = [nis_test(stats.chi2.rvs(dof, size=46, random_state=rng), dof) for _ in range(2000)]
        false_alarms = np.mean([not r.consistent for r in runs])
        assert false_alarms < 0.004  # the test's tail is 0.1 %
        assert all(r.n_updates == 23 for r in runs)  # the later half
        assert not nis_test(3.0 * stats.chi2.rvs(dof, size=46, random_state=rng), dof).consistent
    assert nis_test([1.0] * 8, 1) is None  # four updates in the later half: too few to say
    with pytest.raises(ValueError, match="dof=0"):
        nis_test([1.0] * 20, 0)


def test_the_one_kalman_update_matches_the_textbook_form():
    """The written-out small-matrix update against the matrix form (Joseph), on random cases."""
    from gyrocompass.core.estimation.kalman import kalman_update

    rng = np.random.default_rng(0)
    for n, m in ((2, 1), (2, 2), (3, 2)):
        for _ in range(100):
            A = rng.normal(size=(n, n))
            P = A @ A.T + 0.1 * np.eye(n)
            B = rng.normal(size=(m, m))
            R = B @ B.T + 0.1 * np.eye(m)
            x, H, z, h = rng.normal(size=n), rng.normal(size=(m, n)), rng.normal(size=m), rng.normal(size=m)
            S = H @ P @ H.T + R
            K = P @ H.T @ np.linalg.inv(S)
            IKH = np.eye(n) - K @ H
            up = kalman_update(x, P, z, h, H, R)
            np.testing.assert_allclose(up.x, x + K @ (z - h), rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(up.P, IKH @ P @ IKH.T + K @ R @ K.T, rtol=1e-9, atol=1e-12)
            assert up.nis == pytest.approx(float((z - h) @ np.linalg.solve(S, z - h)), rel=1e-9)


@pytest.mark.parametrize("sensor", ["scc1300-d02", "adis16495", "stim300", "bmi160"])
def test_the_recursive_whitening_is_the_dense_cholesky_factor(sensor):
    """DwellWhitening's rows (a few numbers per noise term and dwell) against the inverse of the
    dense Cholesky factor of the noise model's covariance of the same dwells (numpy), on uneven
    dwells and gaps; and its whitening of columns zero before a dwell (the bias-step search's)."""
    from gyrocompass.core.estimation.whitening import DwellWhitening

    model = NoiseModel(load_sensor(sensor))
    rng = np.random.default_rng(1)
    n = 90
    T = rng.uniform(40, 320, n)
    s = np.cumsum(np.r_[0, (T + rng.uniform(5, 30, n))[:-1]])
    C = model.dwell_mean_covariance_rad2_s2(s, T)
    L = np.linalg.cholesky(C)
    V = rng.standard_normal((n, 4))
    want = np.linalg.solve(L, V)
    white = DwellWhitening(model, 4)
    got = np.array([white.add(np.array([s[i]]), np.array([T[i]]), V[i][None])[0] for i in range(n)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())
    np.testing.assert_allclose(white.G[0], want.T @ want, rtol=1e-9)
    lo = 60
    U = np.tril(np.ones((n - lo, n - lo)))
    dense = np.zeros((n, n - lo))
    dense[lo:] = U
    np.testing.assert_allclose(white.whiten_from(0, lo, U), np.linalg.solve(L, dense)[lo:], rtol=0,
                               atol=1e-9 * np.abs(want).max())


def _run_told(seed, *, r_scale=1.0, kt_scale=1.0, dT_mean=0.0, steps=40, prior_sd_deg=5.0):
    """The seek of ``_run_seek`` with the filter told a noise sd ``r_scale`` times the truth's and
    a temperature coefficient ``kt_scale`` times it; ``dT_mean`` is a steady warm-up per pair."""
    rng = np.random.default_rng(seed)
    k_t = 5e-4 * RAD_PER_DEG
    truth = _tuning(61.449, k_t=k_t)
    told = _tuning(61.449, r_rate=truth.r_rate_rad2_s2 * r_scale**2, k_t=k_t * kt_scale)
    a = truth.amplitude_rad_s
    psi = math.pi / 2
    ekf = PaperEKF(told, psi_rad=psi + rng.normal() * prior_sd_deg * RAD_PER_DEG,
                   psi_var_rad2=(prior_sd_deg * RAD_PER_DEG) ** 2)
    for _ in range(steps):
        dT = dT_mean + rng.normal() * 0.05
        z1 = a * math.cos(psi) + k_t * dT + rng.normal() * math.sqrt(truth.r_rate_rad2_s2)
        ekf.update(z1, dT + rng.normal() * math.sqrt(truth.r_temp_c2))
        gamma = math.pi / 2 - ekf.x[0]
        psi += gamma + rng.normal() * math.sqrt(truth.q_psi_rad2)
        ekf.predict(gamma)
    return float(wrap_rad_pi(ekf.x[0] - psi)), float(ekf.P[0, 0])


@pytest.mark.parametrize("r_scale", [0.7, 1.3])
def test_a_filter_told_the_wrong_noise_covers_what_gaussian_algebra_says(r_scale):
    # Told a noise sd r_scale times the truth, the filter's weights barely change (the prior holds
    # a few per cent of the information) but its variance scales by r_scale^2: its 2-sigma covers
    # P(|Z| < 2 r_scale), 83.8 % for 0.7 (overconfident) and 99.1 % for 1.3 (too cautious).
    # 1000 runs: binomial sd 0.012 at 84 %; the band +-0.04 is 3.4 of them.
    runs = np.array([_run_told(s, r_scale=r_scale) for s in range(1000)])
    errs, vars_ = runs.T
    expected = 2 * stats.norm.cdf(2 * r_scale) - 1
    coverage = np.mean(np.abs(errs) <= 2 * np.sqrt(vars_))
    assert coverage == pytest.approx(expected, abs=0.04), (coverage, expected)
    if r_scale < 1:
        assert coverage < 0.9  # and so the coverage tests (tests/experiments) would catch it


def test_a_filter_told_half_the_temperature_coefficient_keeps_half_a_warm_ups_bias():
    # A steady warm-up of 0.2 degC per pair half: with k_T told at half its value the filter
    # removes half the temperature-driven bias, and the heading keeps the rest: at east
    # d(A cos psi)/d psi = -A, so a bias b left over shifts the heading by -b / A, here
    # -k_T dT / (2 A) = -1.4 deg, with the 2-sigma unaware of it.  Right-told, it keeps none.
    k_t = 5e-4 * RAD_PER_DEG
    a = _tuning(61.449).amplitude_rad_s
    offset_deg = math.degrees(k_t * 0.2 / (2 * a))
    for kt_scale, expected in ((1.0, 0.0), (0.5, -offset_deg)):
        errs = np.degrees([_run_told(s, kt_scale=kt_scale, dT_mean=0.2)[0] for s in range(300)])
        se = errs.std(ddof=1) / math.sqrt(errs.size)
        assert abs(errs.mean() - expected) < 4 * se + 0.05 * offset_deg, (kt_scale, errs.mean(), expected)
