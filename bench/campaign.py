"""Monte-Carlo reproduction of the paper's experiments on the simulated rig (many seeds).

    python bench/campaign.py --protocol seek --seeds 20 [--rate 50] [--prior stated|sweep] [--sensor NAME]
        [--estimator paper-ekf|batch-gn] [--target-two-sigma DEG] [--initial-offset DEG] [--replay NAME]

Prints, over the seeds, the final 2-sigma and the fraction of runs whose true error lies inside
it (seek), or the 2-sigma and the fraction within 10 % of the theoretical Earth rate (earth-rate).
Runs on two worker processes, with no session on disk (gyrocompass.campaigns).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from gyrocompass.campaigns.runs import RunSpec, campaign, run_one
from gyrocompass.core.conventions import SECONDS_PER_HOUR
from gyrocompass.devices.sim.rig import SimRigConfig
from gyrocompass.devices.sim.world import Truth
from gyrocompass.experiments.earth_rate import EarthRateConfig
from gyrocompass.experiments.seek import SeekConfig
from gyrocompass.io.sensor_files import load_sensor

LATITUDE_DEG = 61.449


def specs(protocol: str, seeds: int, rate: float, duration_h: float | None = None, dwell_s: float = 300.0,
          prior: str = "stated", sensor: str = "scc1300-d02", estimator: str = "paper-ekf",
          target: float | None = None, initial_offset: float = 90.0, replay: str | None = None) -> list[RunSpec]:
    """The runs of a campaign: seeds 0..n-1 of the paper's setup."""
    spec = load_sensor(sensor)
    spec = spec.with_changes(sample_rate_hz=rate, bandwidth_hz=min(spec.bandwidth_hz, rate / 2))
    out = []
    for seed in range(seeds):
        if protocol == "seek":
            truth = Truth(LATITUDE_DEG, 90.0 - initial_offset)
            cfg = SeekConfig(latitude_deg=LATITUDE_DEG, sensor=spec, dwell_s=dwell_s,
                             duration_s=(duration_h or 8.0) * SECONDS_PER_HOUR, prior=prior, estimator=estimator,
                             target_two_sigma_deg=target)
        else:
            truth = Truth(LATITUDE_DEG, 0.0)
            cfg = EarthRateConfig(latitude_deg=LATITUDE_DEG, sensor=spec, dwell_s=dwell_s,
                                  duration_s=(duration_h or 16.0) * SECONDS_PER_HOUR, known_heading_deg=0.0)
        out.append(RunSpec(protocol, cfg, SimRigConfig(sensor=spec, truth=truth, seed=seed),
                           (replay,) if replay else ()))
    return out


def run(protocol: str, seeds: int, rate: float, workers: int = 2, **kwargs) -> list[dict]:
    """Each run's result of the reported estimator (or of ``replay``)."""
    wanted = kwargs.get("replay") or (kwargs.get("estimator", "paper-ekf") if protocol == "seek" else protocol)
    with ProcessPoolExecutor(max_workers=workers) as ex:
        return [r[wanted] for r in campaign(specs(protocol, seeds, rate, **kwargs), ex, run_one)]


def main() -> int:
    """Command line of the benchmark."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--protocol", choices=["seek", "earth-rate"], default="seek")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--duration-h", type=float, default=None)
    ap.add_argument("--dwell-s", type=float, default=300.0)
    ap.add_argument("--replay", default=None, help="seek: score this estimator on the same dwells instead")
    ap.add_argument("--prior", choices=["stated", "sweep"], default="stated")
    ap.add_argument("--sensor", default="scc1300-d02")
    ap.add_argument("--estimator", default="paper-ekf")
    ap.add_argument("--target-two-sigma", type=float, default=None)
    ap.add_argument("--initial-offset", type=float, default=90.0)
    a = ap.parse_args()
    res = run(a.protocol, a.seeds, a.rate, duration_h=a.duration_h, dwell_s=a.dwell_s, replay=a.replay, prior=a.prior,
              sensor=a.sensor, estimator=a.estimator, target=a.target_two_sigma, initial_offset=a.initial_offset)
    if a.protocol == "seek":
        s2 = np.array([r["heading_two_sigma_deg"] for r in res])
        err = np.array([r["error_deg"] for r in res])
        print(json.dumps({"estimator": res[0]["estimator"], "two_sigma_deg_median": float(np.median(s2)),
                          "two_sigma_deg_range": [float(s2.min()), float(s2.max())],
                          "inside_two_sigma": float(np.mean(np.abs(err) <= s2)), "mean_error_deg": float(np.mean(err)),
                          "rms_error_deg": float(np.sqrt(np.mean(err**2))),
                          "warned": float(np.mean(["warning" in r for r in res])),
                          "elapsed_h_median": float(np.median([r["elapsed_s"] for r in res])) / 3600}))
    else:
        s2 = np.array([r["earth_rate_two_sigma_deg_s"] for r in res])
        rel = np.array([r["relative_error"] for r in res])
        w = np.array([r["earth_rate_deg_s"] for r in res])
        theo = res[0]["theoretical_earth_rate_deg_s"]
        print(json.dumps({"two_sigma_deg_s_median": float(np.median(s2)), "within_10_percent": float(np.mean(np.abs(rel) < 0.1)),
                          "inside_two_sigma": float(np.mean(np.abs(w - theo) <= s2)), "rms_error_deg_s": float(np.sqrt(np.mean((w - theo) ** 2)))}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
