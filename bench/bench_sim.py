"""Simulated gyro throughput: the full error model at 1 kHz against numpy drawing normals.

Both run in this process, one after the other, on one core, for the same number of samples.
Targets: at least 20 million samples per second, and at most 3x the time numpy needs merely to
draw that many standard normal variates.

    python bench/bench_sim.py [--samples 2e7]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from gyrocompass.devices.sim.sim_rig import make_sim_rig  # noqa: E402
from gyrocompass.devices.sim.world import Truth  # noqa: E402
from gyrocompass.io.sensor_files import load_sensor  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=float, default=2e7)
    args = ap.parse_args()
    n = int(args.samples)
    spec = load_sensor("scc1300-d02")  # every term of the model is on: flicker, walk, temperature, ...
    fs = spec.sample_rate_hz
    warm = make_sim_rig(spec, Truth(61.449, 90.0), seed=0)  # compile the kernels outside the timing
    warm.clock.sleep(10.0)
    warm.gyro.read()

    rig = make_sim_rig(spec, Truth(61.449, 90.0), seed=1)
    t0 = time.perf_counter()
    produced = 0
    for _ in range(0, n, 1 << 20):
        k = min(1 << 20, n - produced)
        rig.clock.sleep(k / fs)
        produced += rig.gyro.read().n
    t_sim = time.perf_counter() - t0

    rng = np.random.default_rng(1)
    buf = np.empty(1 << 20)
    t0 = time.perf_counter()
    drawn = 0
    while drawn < n:
        k = min(1 << 20, n - drawn)
        rng.standard_normal(k, out=buf[:k])
        drawn += k
    t_normal = time.perf_counter() - t0

    rate = produced / t_sim
    ratio = t_sim / t_normal
    print(f"samples {produced:.3g}: simulated gyro {t_sim:.2f} s ({rate / 1e6:.1f} M samples/s, target >= 20); "
          f"numpy normals {t_normal:.2f} s; ratio {ratio:.2f} (target <= 3)")
    return 0 if (rate >= 20e6 and ratio <= 3.0) else 1


if __name__ == "__main__":
    sys.exit(main())
