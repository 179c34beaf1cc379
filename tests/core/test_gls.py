"""The GLS heading estimator against independent references: the Cramer-Rao bound computed from
the full covariance matrix, the least-squares fit for white noise, a closed-form truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrocompass.core.conventions import RAD_PER_DEG, wrap_rad_pi
from gyrocompass.core.estimation import bounds
from gyrocompass.core.estimation.gls import GLSEstimator
from gyrocompass.core.estimation.measurements import Dwell, difference_pair
from gyrocompass.core.estimation.noise_model import NoiseModel, paper_ekf_tuning
from gyrocompass.io.sensor_files import load_sensor

LAT = 61.449


def _estimator(spec, stage_sd=0.0):
    model = NoiseModel(spec)
    tun = paper_ekf_tuning(model, latitude_rad=LAT * RAD_PER_DEG, dwell_s=300.0, stage_position_sd_deg=stage_sd)
    est = GLSEstimator(tun, model=model, stage_position_sd_deg=stage_sd)
    est.start(0.0, math.pi**2, 0.0)
    return est, model, tun


def _feed(est, angles_deg, means_deg_s, temps, dwell_s=300.0, gap_s=20.0):
    t = 0.0
    dwells = []
    for ang, mu, temp in zip(angles_deg, means_deg_s, temps):
        dwells.append(Dwell(t, t + dwell_s, ang, mu, temp, int(dwell_s * 20), 600))
        t += dwell_s + gap_s
    for plus, minus in zip(dwells[0::2], dwells[1::2]):
        est.predict(0.0)
        est.update(difference_pair(plus, minus))
    return dwells


def test_the_reported_noise_variance_is_the_cramer_rao_bound_of_the_same_dwells():
    # flicker and random walk on: the two computations share only the covariance formulas
    spec = load_sensor("adis16495").with_changes(temp_coeff_deg_s_per_c=0.0)
    est, model, tun = _estimator(spec)
    rng = np.random.default_rng(3)
    psi0 = math.radians(20.0)
    angles = []
    for k in range(30):
        a = float(rng.uniform(40, 140))
        angles += [a, a + 180.0]
    A = tun.amplitude_rad_s
    means = [math.degrees(A * math.cos(psi0 + math.radians(a))) for a in angles]
    temps = [25.0 + 0.01 * i for i in range(len(angles))]  # a slow drift: the coefficient is estimable
    dwells = _feed(est, angles, means, temps)
    fit = est.fit()
    crb = bounds.cramer_rao_sequence(model, bounds.Schedule(np.array([d.t_start_s for d in dwells]),
                                                            np.array([d.t_end_s - d.t_start_s for d in dwells]),
                                                            np.radians(angles)), psi0_rad=psi0, amplitude_rad_s=A)[-1]
    # noiseless means: the fit sits on the truth, and its variance with the temperature known
    # is exactly the bound (both: bias as the only nuisance)
    assert abs(float(wrap_rad_pi(fit.heading_rad - psi0))) < 1e-9
    assert fit.noise_var_rad2 / fit.variance_factor == pytest.approx(crb, rel=1e-6)
    assert not fit.ambiguous


def test_with_white_noise_it_is_the_least_squares_fit_of_the_pairs():
    from gyrocompass.core.estimation.batch import global_heading_fit

    spec = load_sensor("scc1300-d02").with_changes(bias_instability_deg_h=0.0, rrw_deg_h_rth=0.0,
                                                    temp_coeff_deg_s_per_c=0.0)
    est, model, tun = _estimator(spec)
    rng = np.random.default_rng(5)
    psi0 = math.radians(-70.0)
    A = tun.amplitude_rad_s
    sd = math.degrees(math.sqrt(float(model.white_mean_var_deg2_s2(300.0)) * RAD_PER_DEG**2))
    angles, means = [], []
    for k in range(20):
        a = float(rng.uniform(0, 360))
        for b in (a, a + 180.0):
            angles.append(b)
            means.append(math.degrees(A * math.cos(psi0 + math.radians(b))) + 0.3 + sd * rng.standard_normal())
    _feed(est, angles, means, [25.0] * len(angles))
    fit = est.fit()
    pairs_z = [0.5 * math.radians(means[i] - means[i + 1]) for i in range(0, len(means), 2)]
    ls = global_heading_fit(np.radians(angles[0::2]), pairs_z, amplitude_rad_s=A, sigma_rad_s=1.0)
    # white noise, a constant bias: differencing the pairs loses nothing, so the two coincide
    assert abs(float(wrap_rad_pi(fit.heading_rad - ls.psi_rad))) < 1e-9


def test_its_state_round_trips_to_the_bit_and_an_east_held_run_is_ambiguous():
    spec = load_sensor("scc1300-d02")
    est, model, tun = _estimator(spec, stage_sd=0.005)
    A = tun.amplitude_rad_s
    psi0 = math.radians(90.0 - 2.0)  # the axis held 2 deg from east at every pair
    angles = [0.0, 180.0, 1.0, 181.0, -1.0, 179.0]
    means = [math.degrees(A * math.cos(psi0 + math.radians(a))) for a in angles]
    _feed(est, angles, means, [25.0 + 0.1 * i for i in range(6)])
    fit = est.fit()
    # pairs at one position cannot tell east from west: the mirror minimum is as deep
    assert fit is not None and fit.ambiguous and est.diagnostics()["quadrant_ambiguous"]
    report = est.estimate()
    assert 2 * math.sqrt(report.var_rad2) > math.radians(90)  # the 2-sigma spans both
    twin, _, _ = _estimator(spec, stage_sd=0.005)
    twin.load_state_dict(est.state_dict())
    assert twin.estimate() == report
    assert twin.fit() == fit


@pytest.mark.parametrize("angles", [[0.0, 180.0, 1.0, 181.0, -1.0, 179.0],  # held at one place: ambiguous
                                    [0.0, 180.0, 90.0, 270.0, 45.0, 225.0, 100.0, 280.0]])
def test_a_live_runs_fit_in_floats_is_the_batch_of_ones_to_the_bit(angles):
    # the live estimator refits with gls_fit.fit_gram and the float path of reported_var_rad2; a
    # campaign's batched engine with fit_grams and the array path: the same figures, bit for bit
    from gyrocompass.core.estimation.gls import GLSFit
    from gyrocompass.core.estimation.gls_fit import fit_grams, reported_var_rad2

    spec = load_sensor("scc1300-d02")
    est, _, tun = _estimator(spec, stage_sd=0.005)
    rng = np.random.default_rng(3)
    means = [math.degrees(tun.amplitude_rad_s * math.cos(0.7 + math.radians(a))) + 1e-4 * rng.standard_normal()
             for a in angles]
    _feed(est, angles, means, [25.0 + 0.1 * i for i in range(len(angles))])
    live = est.fit()
    batch = fit_grams(est._G[None], np.array([len(angles)]), tun.amplitude_rad_s,
                      np.array([est.stage_var_per_move_rad2 * est.moves / 3.0]), np.array([True]))
    assert live is not None and live == GLSFit.of_run(batch, 0)
    other = math.nan if live.other_heading_rad is None else live.other_heading_rad
    assert live.ambiguous == (len(angles) == 6)
    one = reported_var_rad2(live.heading_var_rad2, live.dof, live.ambiguous, other, live.heading_rad)
    many = reported_var_rad2(batch.heading_var_rad2, batch.dof, batch.ambiguous, batch.other_heading_rad,
                             batch.heading_rad)
    assert isinstance(one, float) and one == float(many[0])
