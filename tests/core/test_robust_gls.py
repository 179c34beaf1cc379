"""``best`` leaves out the dwells a lab's spikes ruin, and only those, and its 2-sigma stays honest.

The dwell means come from a generator written here, not from the package's simulators: the
Earth rate at each dwell's true angle, a turn-on bias, white noise of the sensor's angle random
walk (optionally 30 % above what the estimator is told), and rate spikes of 1 deg/s for 2 s
arriving four times per 8 h on average (Poisson), averaged into whatever dwell they fall in.
The schedule is the seek's: a pair at the stage zero, one a quarter turn on, then pairs at the
estimated east; 5-min dwells, 20 s between them, 8 h.  Each run's noise is drawn once and fed
with and without the spikes, so the comparison is paired.

Counts are chosen from the binomial: with 600 runs, an interval that covers 95.45 % has 557 to
591 inside with probability 0.998, one that covers 90 % with probability 0.010 (and one that
covers 99 %, too wide, with 0.15).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrocompass.core.conventions import RAD_PER_DEG, wrap_deg_180
from gyrocompass.core.estimation.gls import BestEstimator, GLSEstimator
from gyrocompass.core.estimation.measurements import Dwell, difference_pair
from gyrocompass.core.estimation.noise_model import NoiseModel, paper_ekf_tuning
from gyrocompass.io.sensor_files import load_sensor

LAT = 61.449
EARTH_RATE_DEG_S = 360.0 / 86164.0905  # WGS84's sidereal day
A_DEG_S = EARTH_RATE_DEG_S * math.cos(math.radians(LAT))  # what a levelled axis at east senses
DWELL_S, GAP_S, DURATION_S = 300.0, 20.0, 8 * 3600.0
SPEC = load_sensor("scc1300-d02").with_changes(bias_instability_deg_h=0.0, rrw_deg_h_rth=0.0, temp_coeff_deg_s_per_c=0.0,
                                               rate_ramp_deg_h2=0.0)
WHITE_SD_DEG_S = SPEC.arw_deg_rth / 60.0 / math.sqrt(DWELL_S)  # deg/sqrt(h) to deg/sqrt(s), over a dwell
RUNS, NEED, MOST = 600, 557, 591
#: The plain fit, shown hurt by the spikes, on the first 200 runs only (400 of the 1800 seeks a
#: noise scale fewer): over them its p95 is 2.6 and 1.8 times the clean one's at the two noise scales, above
#: the 1.5 asked (2.2 to 2.5 over all 600).
PLAIN_RUNS = 200


def _estimator(cls):
    model = NoiseModel(SPEC)
    tun = paper_ekf_tuning(model, latitude_rad=LAT * RAD_PER_DEG, dwell_s=DWELL_S, stage_position_sd_deg=0.0)
    est = cls(tun, model=model, stage_position_sd_deg=0.0)
    est.start(math.radians(90.0), math.radians(45.0) ** 2, 0.0)
    return est


def _spikes(rng) -> list[tuple[float, float, float]]:
    n = rng.poisson(4.0)
    starts = rng.uniform(0.0, DURATION_S, n)
    return [(s, s + 2.0, float(rng.choice([-1.0, 1.0]))) for s in starts]


def _spike_mean(spikes, t0: float, t1: float) -> float:
    return sum(rate * max(0.0, min(t1, end) - max(t0, start)) for start, end, rate in spikes) / (t1 - t0)


def _run(cls, truth_deg: float, noise: np.ndarray, bias: float, spikes) -> tuple[float, float, int]:
    """One seek of dwell means: (error deg, 2-sigma deg, dwells left out)."""
    est = _estimator(cls)
    t, k = 0.0, 0
    while t + 2 * (DWELL_S + GAP_S) <= DURATION_S + 1e-9:
        rep = est.estimate()
        if k < 2 or rep is None:
            stage = 90.0 * k
        else:
            stage = 90.0 - math.degrees(rep.heading_rad)  # the axis at the estimated east
        dwells = []
        for angle in (stage, stage + 180.0):
            t0, t1 = t + GAP_S, t + GAP_S + DWELL_S
            mean = A_DEG_S * math.cos(math.radians(truth_deg + angle)) + bias + noise[len(dwells) + 2 * k]
            dwells.append(Dwell(t0, t1, angle, mean + _spike_mean(spikes, t0, t1), 25.0, int(DWELL_S * 100), 600))
            t = t1
        est.predict(math.radians(180.0))
        est.update(difference_pair(*dwells))
        k += 1
    rep = est.estimate()
    err = float(wrap_deg_180(math.degrees(rep.heading_rad) - truth_deg))
    return err, 2.0 * math.degrees(math.sqrt(rep.var_rad2)), len(getattr(est, "excluded", []))


def _campaign(noise_scale: float, seed: int):
    rng = np.random.default_rng(seed)
    clean, spiky_gls, spiky_best = [], [], []
    hits = 0
    for i in range(RUNS):
        truth = float(rng.uniform(-180.0, 180.0))
        noise = rng.standard_normal(200) * WHITE_SD_DEG_S * noise_scale
        bias = float(rng.normal(0.0, 0.05))
        spikes = _spikes(rng)
        hits += len(spikes)
        clean.append(_run(BestEstimator, truth, noise, bias, []))
        if i < PLAIN_RUNS:
            spiky_gls.append(_run(GLSEstimator, truth, noise, bias, spikes))
        spiky_best.append(_run(BestEstimator, truth, noise, bias, spikes))
    return np.array(clean), np.array(spiky_gls), np.array(spiky_best), hits


@pytest.mark.slow
@pytest.mark.parametrize("noise_scale", [1.0, 1.3])
def test_spikes_are_left_out_and_the_two_sigma_stays_honest(noise_scale):
    clean, spiky_gls, spiky_best, hits = _campaign(noise_scale, seed=int(noise_scale * 10))
    p95 = lambda runs: float(np.percentile(np.abs(runs[:, 0]), 95))  # noqa: E731
    # the spikes hurt the plain fit, and the screened one hardly: within 15 % of the clean p95
    assert p95(spiky_gls) > 1.5 * p95(clean[:PLAIN_RUNS]), (p95(spiky_gls), p95(clean[:PLAIN_RUNS]))
    assert p95(spiky_best) <= 1.15 * p95(clean), (p95(spiky_best), p95(clean))
    # honest 2-sigma, spikes or not, the sensor's file right or its noise 30 % low
    for runs in (clean, spiky_best):
        inside = int(np.sum(np.abs(runs[:, 0]) <= runs[:, 1]))
        assert NEED <= inside <= MOST, inside
    # the clean runs lose (almost) nothing: at 5 sigma, about 1 in 2 million dwells
    assert clean[:, 2].sum() <= 2
    # and about one dwell per spike is left out (a spike in a gap or split across a dwell's end
    # may stay below the threshold, none is left out twice)
    assert 0.7 * hits <= spiky_best[:, 2].sum() <= 1.05 * hits, (spiky_best[:, 2].sum(), hits)


def test_a_single_wild_dwell_is_left_out_and_the_plain_fit_is_not_spared():
    rng = np.random.default_rng(4)
    noise = rng.standard_normal(200) * WHITE_SD_DEG_S
    # one 1 deg/s spike for 2 s inside the 11th dwell (3220 s to 3520 s into the run)
    spike = [(3300.0, 3302.0, 1.0)]
    est_err, _, left_out = _run(BestEstimator, 37.0, noise, 0.01, spike)
    plain_err, _, plain_left_out = _run(GLSEstimator, 37.0, noise, 0.01, spike)
    clean_err, _, _ = _run(BestEstimator, 37.0, noise, 0.01, [])
    assert left_out == 1 and plain_left_out == 0
    assert abs(est_err - clean_err) < 0.3 * abs(plain_err - clean_err), (est_err, plain_err, clean_err)


def test_what_was_left_out_survives_a_checkpoint():
    rng = np.random.default_rng(8)
    est = _estimator(BestEstimator)
    t = 0.0
    for k in range(20):
        dwells = []
        for angle in (90.0 * min(k, 1), 90.0 * min(k, 1) + 180.0):
            mean = A_DEG_S * math.cos(math.radians(30.0 + angle)) + WHITE_SD_DEG_S * rng.standard_normal()
            if k == 9 and angle < 180.0:
                mean += 0.0067  # the spike's share of a 5-min dwell
            dwells.append(Dwell(t, t + DWELL_S, angle, mean, 25.0, 30000, 600))
            t += DWELL_S + GAP_S
        est.update(difference_pair(*dwells))
    before = est.estimate()
    diag = est.diagnostics()
    assert len(est.excluded) == 1 and diag["excluded_dwells"] == 1
    assert diag["excluded_dwell_starts_s"] == [pytest.approx(18 * (DWELL_S + GAP_S))]  # pair 9's first dwell
    again = _estimator(BestEstimator)
    again.load_state_dict(est.state_dict())
    after = again.estimate()
    assert again.excluded == est.excluded
    assert after.heading_rad == before.heading_rad and after.var_rad2 == before.var_rad2
