"""``best``'s 2-sigma stays honest on flicker noise it was not modelled on.

The estimators' noise model writes flicker (1/f) noise as a sum of Gauss-Markov processes, and
the package's simulators draw it that way.  Here the dwell means come from
:mod:`spectral_noise` instead (flicker by spectral synthesis, IEEE Std 952's spectrum, written
apart from the package; white noise, a turn-on bias, and a temperature profile of its own through
a coefficient the estimator is not told), for a flicker-limited gyro: the ADIS16495 preset
(ARW 0.09 deg/sqrt(h), bias instability 0.8 deg/h) at 45 deg latitude, 44-s dwells 20 s apart
(the dwell ``predict`` recommends for it), 2 h, true headings uniform over the circle, the seek's
schedule (a pair at the stage zero, one a quarter turn on, then pairs at the estimated east).

Counts from the binomial: with 400 runs, an interval that covers 95.45 % has 370 to 391 inside
with probability 0.991; one that covers 90 % reaches 370 with probability 0.052, one that covers
99 % (too wide) stays at or below 391 with probability 0.021.  Measured: 381 and 383 inside, the
95th percentile of the error 1.006 deg against the bound's 1.005 deg.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from gyrocompass.core.conventions import RAD_PER_DEG, wrap_deg_180
from gyrocompass.core.estimation import bounds
from gyrocompass.core.estimation.gls import BestEstimator
from gyrocompass.core.estimation.measurements import Dwell, difference_pair
from gyrocompass.core.estimation.noise_model import NoiseModel, paper_ekf_tuning
from gyrocompass.io.sensor_files import load_sensor
from spectral_noise import FLICKER_FLOOR, adev_at, flicker_series, temperature_c

LAT = 45.0
EARTH_RATE_DEG_S = 360.0 / 86164.0905  # a sidereal day
A_DEG_S = EARTH_RATE_DEG_S * math.cos(math.radians(LAT))
DWELL_S, GAP_S, DURATION_S = 44, 20, 7200
SPEC = load_sensor("adis16495")
ARW_DEG_RTS = SPEC.arw_deg_rth / 60.0  # deg/sqrt(h) -> deg/sqrt(s)
B_DEG_S = SPEC.bias_instability_deg_h / 3600.0  # the bias-instability coefficient, deg/s
TEMP_COEFF = 5e-4  # deg/s per degC, not told to the estimator
RUNS, NEED, MOST = 400, 370, 391
#: A bias step: 0.002 deg/s, about 9 times a 44-s dwell's noise and 0.7 times the Earth's rate.
STEP_DEG_S = 0.002


def test_the_generator_has_ieee_952s_flicker_floor():
    # the outside reference: the Allan deviation of flicker noise is 0.664 B at every tau
    rng = np.random.default_rng(0)
    x = np.concatenate([flicker_series(rng, B_DEG_S, 1 << 17) for _ in range(4)])
    for m in (10, 100, 1000):
        assert adev_at(x, m) == pytest.approx(FLICKER_FLOOR * B_DEG_S, rel=0.06), m


@functools.cache
def _mean_temperature_c(t0: int, t1: int) -> float:
    """The mean of the 1-s temperatures over [t0, t1) (every run's dwells share their times)."""
    return float(np.mean(temperature_c(np.arange(t0, t1) + 0.5)))


def _run(rng, told, truth_deg: float, steps_per_hour: float = 0.0) -> tuple[float, float]:
    """One seek on the independent generator: (error, reported 2-sigma), deg; with bias steps of
    STEP_DEG_S (either sign) at uniform random times, ``steps_per_hour`` of them an hour."""
    model = NoiseModel(told)
    tuning = paper_ekf_tuning(model, latitude_rad=LAT * RAD_PER_DEG, dwell_s=DWELL_S, stage_position_sd_deg=0.0)
    est = BestEstimator(tuning, model=model, stage_position_sd_deg=0.0)
    est.start(math.radians(90.0), math.radians(45.0) ** 2, 0.0)
    flicker = np.concatenate(([0.0], np.cumsum(flicker_series(rng, B_DEG_S, 1 << 14))))  # its running sum
    bias = float(rng.normal(0.0, 0.05))
    n_steps = int(round(steps_per_hour * DURATION_S / 3600.0))
    step_at = rng.uniform(0.0, DURATION_S, n_steps)
    step_size = STEP_DEG_S * np.where(rng.random(n_steps) < 0.5, -1.0, 1.0)

    def stepped(t0: int, t1: int) -> float:  # the steps' share of the mean over [t0, t1)
        if not n_steps:
            return 0.0
        return float(np.sum(step_size * np.clip((t1 - np.maximum(step_at, t0)) / (t1 - t0), 0.0, 1.0)))

    t, k = 0, 0
    while t + 2 * (DWELL_S + GAP_S) <= DURATION_S:
        rep = est.estimate()
        stage = 90.0 * k if (k < 2 or rep is None) else 90.0 - math.degrees(rep.heading_rad)
        dwells = []
        for angle in (stage, stage + 180.0):
            t0, t1 = t + GAP_S, t + GAP_S + DWELL_S
            temp = _mean_temperature_c(t0, t1)
            mean = (A_DEG_S * math.cos(math.radians(truth_deg + angle)) + bias + stepped(t0, t1)
                    + float(flicker[t1] - flicker[t0]) / (t1 - t0)
                    + TEMP_COEFF * (temp - 21.0) + ARW_DEG_RTS / math.sqrt(DWELL_S) * float(rng.standard_normal()))
            reading = temp + 0.01 * float(rng.standard_normal())
            dwells.append(Dwell(float(t0), float(t1), angle, mean, reading, DWELL_S * 100, 2 * DWELL_S))
            t = t1
        est.predict(math.radians(180.0))
        est.update(difference_pair(*dwells))
        k += 1
    rep = est.estimate()
    return float(wrap_deg_180(math.degrees(rep.heading_rad) - truth_deg)), 2.0 * math.degrees(math.sqrt(rep.var_rad2))


@pytest.mark.slow
@pytest.mark.parametrize("noise_scale", [1.0, 0.7])
def test_best_is_honest_on_spectral_flicker_with_the_file_right_or_thirty_percent_low(noise_scale):
    told = SPEC.with_changes(arw_deg_rth=SPEC.arw_deg_rth * noise_scale,
                             bias_instability_deg_h=SPEC.bias_instability_deg_h * noise_scale)
    rng = np.random.default_rng(int(100 * noise_scale))
    runs = np.array([_run(rng, told, float(rng.uniform(-180.0, 180.0))) for _ in range(RUNS)])
    inside = int(np.sum(np.abs(runs[:, 0]) <= runs[:, 1]))
    assert NEED <= inside <= MOST, inside
    assert abs(float(np.mean(runs[:, 0]))) < 3 * float(np.std(runs[:, 0])) / math.sqrt(RUNS)  # no bias
    if noise_scale == 1.0:
        # and near the bound of this schedule under the sensor's model (the first two pairs a
        # quarter turn apart, the rest at east), though the noise is not the model's
        sched = bounds.with_quarter_turn_start(bounds.two_position_schedule(DWELL_S, GAP_S, DURATION_S))
        crb = bounds.cramer_rao_sequence(NoiseModel(SPEC), sched, psi0_rad=math.pi / 2,
                                         amplitude_rad_s=A_DEG_S * RAD_PER_DEG)
        crb_two_sigma_deg = 2.0 * math.degrees(math.sqrt(crb[-1]))
        p95 = float(np.percentile(np.abs(runs[:, 0]), 95))
        assert p95 <= 1.2 * crb_two_sigma_deg, (p95, crb_two_sigma_deg)


@pytest.mark.slow
def test_best_finds_bias_steps_and_stays_honest():
    # one step an hour on average, of either sign, at times the estimator is not told: the 2-sigma
    # still covers (the binomial counts above) and the error stays within a quarter of the bound
    # of the quiet schedule (measured: 379 inside, p95 1.08 deg against the bound's 1.005; quiet
    # runs of the same seeds: p95 0.98 deg; with the step search off, 397 inside, too wide,
    # p95 1.13 deg and a median 2-sigma of 1.53 against 1.03 deg)
    rng = np.random.default_rng(31)
    steps = np.array([_run(rng, SPEC, float(rng.uniform(-180.0, 180.0)), steps_per_hour=1.0) for _ in range(RUNS)])
    inside = int(np.sum(np.abs(steps[:, 0]) <= steps[:, 1]))
    assert NEED <= inside <= MOST, inside
    sched = bounds.with_quarter_turn_start(bounds.two_position_schedule(DWELL_S, GAP_S, DURATION_S))
    crb = bounds.cramer_rao_sequence(NoiseModel(SPEC), sched, psi0_rad=math.pi / 2, amplitude_rad_s=A_DEG_S * RAD_PER_DEG)
    p95_steps = float(np.percentile(np.abs(steps[:, 0]), 95))
    assert p95_steps <= 1.25 * 2.0 * math.degrees(math.sqrt(crb[-1])), p95_steps
