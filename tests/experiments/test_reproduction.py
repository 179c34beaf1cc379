"""The paper's results, reproduced over many simulated runs (gyrocompass.campaigns, dwell-mean
simulator; tests/campaigns shows it agrees with the full-rate one)."""

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from gyrocompass.campaigns.runs import campaign, make_specs
from gyrocompass.core.conventions import SECONDS_PER_HOUR
from gyrocompass.devices.sim.sim_rig import SimRigConfig
from gyrocompass.devices.sim.world import Truth
from gyrocompass.experiments.earth_rate import EarthRateConfig
from gyrocompass.experiments.seek import SeekConfig
from gyrocompass.io.sensor_files import load_sensor

LAT = 61.449
SPEC = load_sensor("scc1300-d02")
RIG = SimRigConfig(sensor=SPEC, truth=Truth(LAT, 0.0))


def _results(experiment, config, runs, estimators=()):
    specs = make_specs(experiment, config, RIG, runs, root_seed=2012, estimators=estimators)
    with ProcessPoolExecutor(max_workers=2) as ex:
        return campaign(specs, ex, chunk_size=50)


@pytest.mark.slow
def test_seek_eight_hours_from_ninety_degrees_off_east():
    res = _results("seek", SeekConfig(latitude_deg=LAT, sensor=SPEC, estimator="paper-ekf"), 400, estimators=("batch-gn",))
    for name in ("paper-ekf", "batch-gn"):
        s2 = np.array([r.finals[name]["heading_two_sigma_deg"] for r in res])
        # paper: 4.03 deg after 8 h
        assert 3.0 < np.median(s2) < 5.5, (name, np.median(s2))
    # the batch refit's 2-sigma is honest: 400 runs, at least 366 inside.  A 95 % interval passes
    # with probability 0.9995, one that covers 85 % with probability 0.0002 (binomial)
    err = np.array([r.finals["batch-gn"]["error_deg"] for r in res])
    s2 = np.array([r.finals["batch-gn"]["heading_two_sigma_deg"] for r in res])
    assert np.sum(np.abs(err) <= s2) >= 366, np.mean(np.abs(err) <= s2)


@pytest.mark.slow
def test_earth_rate_sixteen_hours():
    cfg = EarthRateConfig(latitude_deg=LAT, sensor=SPEC, duration_s=16 * SECONDS_PER_HOUR, known_heading_deg=0.0)
    res = _results("earth-rate", cfg, 100)
    finals = [r.finals["earth-rate"] for r in res]
    s2 = np.array([f["earth_rate_two_sigma_deg_s"] for f in finals])
    err = np.array([f["earth_rate_deg_s"] for f in finals]) - 1.997e-3  # WGS84 x cos(61.449 deg)
    # paper: 2-sigma 1.932e-4 deg/s after 16 h, which it notes overestimates the actual error
    assert np.all((s2 > 1.2e-4) & (s2 < 3e-4)), s2
    # the 2-sigma is honest: at least 90 of 100 inside.  A 95 % interval passes with probability
    # 0.994, one that covers 85 % with probability 0.099 (binomial)
    assert np.sum(np.abs(err) <= s2) >= 90, np.mean(np.abs(err) <= s2)
