"""The dwell-mean simulator draws what the full-rate simulator produces: the same dwell-mean
variances and neighbour covariances, the same heading errors at the end of a seek, within their
sampling uncertainty; and both agree with the noise model's own covariance of dwell means
(:meth:`NoiseModel.dwell_mean_covariance_rad2_s2`, an independent computation)."""

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from scipy import stats

from gyrocompass.campaigns.runs import campaign, make_specs
from gyrocompass.core.conventions import RAD_PER_DEG, SECONDS_PER_HOUR
from gyrocompass.core.estimation.noise_model import NoiseModel
from gyrocompass.devices.sim.sim_rig import SimRigConfig
from gyrocompass.devices.sim.world import Truth
from gyrocompass.experiments.earth_rate import EarthRateConfig
from gyrocompass.experiments.seek import SeekConfig
from gyrocompass.io.sensor_files import load_sensor

LAT = 61.449
# the paper's gyro at 5 Hz (its bandwidth 2.5 Hz: the full-rate simulator's cost goes with the
# samples, the dwell means' statistics with the angle random walk), every term on but the turn-on
# bias, which is the same in every dwell of a run and would hide the rest; a daily cycle makes the
# temperature work.  Its quantization step is halved to 0.025 deg/s: at 2.5 Hz the white noise of
# a sample (0.019 deg/s, measured) is too far below the part's 0.05-deg/s step for the step to act
# as added noise, and the full-rate dwell means came out 18 % less variable than the noise model,
# which knows no quantization, says (at 10 Hz, 0.027 deg/s a sample, they agreed)
SPEC = load_sensor("scc1300-d02").with_changes(sample_rate_hz=5.0, bandwidth_hz=2.5, quantization_deg_s=0.025,
                                               turn_on_bias_sd_deg_s=0.0)
RIG = SimRigConfig(sensor=SPEC, truth=Truth(LAT, 0.0))
RUNS = 300




def _means_matrix(full_rate: bool) -> np.ndarray:
    from gyrocompass.campaigns.runs import _DwellKeeper
    from gyrocompass.devices.sim.dwell_means import FastSimRig
    from gyrocompass.devices.sim.sim_rig import SimRig
    from gyrocompass.experiments.earth_rate import EarthRate
    from gyrocompass.sessions.runner import run_experiment

    cfg = EarthRateConfig(latitude_deg=LAT, sensor=SPEC, duration_s=2 * SECONDS_PER_HOUR, known_heading_deg=0.0)
    specs = make_specs("earth-rate", cfg, RIG, RUNS, root_seed=7)
    rows = []
    for s in specs:
        keeper = _DwellKeeper()
        run_experiment(EarthRate(cfg), SimRig(s.rig) if full_rate else FastSimRig(s.rig), [keeper])
        rows.append([d.rate_deg_s for _, d in keeper.dwells])
    return np.array(rows), specs, keeper


def _moments(m: np.ndarray):
    c = np.cov(m, rowvar=False)
    return np.diag(c).sum(), np.diag(c, 1).sum()


@pytest.fixture(scope="module")
def dwell_means():
    with ProcessPoolExecutor(max_workers=2) as ex:
        fast, full = ex.map(_means_matrix, (False, True))
    return fast, full


@pytest.mark.slow
def test_dwell_mean_variances_and_neighbour_covariances_agree(dwell_means):
    (fast, specs, keeper), (full, _, _) = dwell_means
    assert fast.shape == full.shape and fast.shape[1] >= 20
    # the noise model's covariance of these very dwells, computed independently of both simulators
    dwells = [d for _, d in keeper.dwells]
    cov = NoiseModel(SPEC).dwell_mean_covariance_rad2_s2([d.t_start_s for d in dwells],
                                                         [d.t_end_s - d.t_start_s for d in dwells]) / RAD_PER_DEG**2
    model = (np.diag(cov).sum(), np.diag(cov, 1).sum())
    rng = np.random.default_rng(1)
    for name, m in (("fast", fast), ("full", full)):
        got = _moments(m)
        boot = np.array([_moments(m[rng.integers(0, RUNS, RUNS)]) for _ in range(300)])
        sd = boot.std(axis=0)
        for i, what in enumerate(("variances", "neighbour covariances")):
            # within four bootstrap sigmas of the model.  Measured: the variances' sum is known to 2 %
            # (white noise makes 78 % of it), the neighbour covariances' to 8.5 % (flicker and random
            # walk only): a white part off by 20 % or a correlated part off by half fails
            assert abs(got[i] - model[i]) < 4 * sd[i], (name, what, got[i], model[i], sd[i])
    # and the two simulators against each other
    diff = np.array(_moments(fast)) - np.array(_moments(full))
    boot = np.array([np.array(_moments(fast[rng.integers(0, RUNS, RUNS)])) - np.array(_moments(full[rng.integers(0, RUNS, RUNS)]))
                     for _ in range(300)])
    assert np.all(np.abs(diff) < 4 * boot.std(axis=0)), (diff, boot.std(axis=0))


def _seek_errors(full_rate: bool) -> np.ndarray:
    cfg = SeekConfig(latitude_deg=LAT, sensor=SPEC, duration_s=2 * SECONDS_PER_HOUR, estimator="paper-ekf")
    specs = make_specs("seek", cfg, RIG, RUNS, root_seed=11, full_rate=full_rate)
    with ProcessPoolExecutor(max_workers=2) as ex:
        res = campaign(specs, ex, chunk_size=25)
    return np.array([r.finals["paper-ekf"]["error_deg"] for r in res]), np.array(
        [r.finals["paper-ekf"]["heading_two_sigma_deg"] for r in res])


@pytest.mark.slow
def test_the_final_heading_error_distribution_agrees():
    fast, fast_2s = _seek_errors(False)
    full, full_2s = _seek_errors(True)
    # same mean (Welch) and same spread (Levene), each at the 0.1 % level: with 300 runs a side of
    # 2-h seeks (errors' spread 3.6 deg) a mean off by 1.2 deg (a third of the spread) fails with
    # 80 % power, and a spread off by 40 % fails
    assert stats.ttest_ind(fast, full, equal_var=False).pvalue > 1e-3, (fast.mean(), full.mean())
    assert stats.levene(fast, full).pvalue > 1e-3, (fast.std(), full.std())
    assert abs(np.median(fast_2s) / np.median(full_2s) - 1) < 0.02  # the filters' own covariance
    assert stats.ks_2samp(fast, full).pvalue > 1e-3
