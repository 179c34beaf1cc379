"""The paper's results, reproduced in simulation over many seeds (gyrocompass.campaigns)."""

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from gyrocompass.campaigns.runs import RunSpec, campaign
from gyrocompass.core.conventions import SECONDS_PER_HOUR
from gyrocompass.devices.sim.rig import SimRigConfig
from gyrocompass.devices.sim.world import Truth
from gyrocompass.experiments.earth_rate import EarthRateConfig
from gyrocompass.experiments.seek import SeekConfig
from gyrocompass.io.sensor_files import load_sensor

LAT = 61.449
SPEC = load_sensor("scc1300-d02").with_changes(sample_rate_hz=20.0, bandwidth_hz=10.0)


def _results(configs, truth):
    specs = [RunSpec(cfg.experiment, cfg, SimRigConfig(sensor=SPEC, truth=truth, seed=s)) for s, cfg in enumerate(configs)]
    with ProcessPoolExecutor(max_workers=2) as ex:
        return [next(iter(r.values())) for r in campaign(specs, ex)]


@pytest.mark.slow
def test_seek_eight_hours_from_ninety_degrees_off_east():
    res = _results([SeekConfig(latitude_deg=LAT, sensor=SPEC)] * 20, Truth(LAT, 0.0))
    s2 = np.array([r["heading_two_sigma_deg"] for r in res])
    err = np.array([r["error_deg"] for r in res])
    # paper: 4.03 deg after 8 h; the honest 2-sigma must also hold the true error
    assert np.all((s2 > 3.0) & (s2 < 5.5)), s2
    assert np.mean(np.abs(err) <= s2) >= 0.9, err


@pytest.mark.slow
def test_earth_rate_sixteen_hours():
    cfg = EarthRateConfig(latitude_deg=LAT, sensor=SPEC, duration_s=16 * SECONDS_PER_HOUR, known_heading_deg=0.0)
    res = _results([cfg] * 20, Truth(LAT, 0.0))
    s2 = np.array([r["earth_rate_two_sigma_deg_s"] for r in res])
    rel = np.array([r["relative_error"] for r in res])
    # paper: 2-sigma 1.932e-4 deg/s after 16 h, which it notes overestimates the actual error
    assert np.all((s2 > 1.2e-4) & (s2 < 3e-4)), s2
    assert np.mean(np.abs(rel) < 0.10) >= 0.9, rel
