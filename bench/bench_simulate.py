"""``gyrocompass simulate`` of 8 h at 1 kHz into Parquet, side by side with numpy drawing and
saving the same four columns (time, rate, temperature, stage angle) the same way.

    python bench/bench_simulate.py [--duration-h 8]

Both run as separate processes from start to end, one after the other.  Target (issue 13): the
simulator takes at most 3 times as long as the baseline.  Prints the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BASELINE = r"""
import sys, numpy as np, pyarrow as pa, pyarrow.parquet as pq
n, path = int(sys.argv[1]), sys.argv[2]
rng = np.random.default_rng(1)
schema = pa.schema([(c, pa.float64()) for c in ("time_s", "rate_deg_s", "temperature_c", "stage_angle_deg")])
with pq.ParquetWriter(path, schema, compression="zstd") as w:
    for i in range(0, n, 1 << 20):
        k = min(1 << 20, n - i)
        w.write_table(pa.table({"time_s": (i + np.arange(k)) / 1000.0, "rate_deg_s": rng.standard_normal(k),
                                "temperature_c": 25.0 + 0.1 * rng.standard_normal(k),
                                "stage_angle_deg": np.zeros(k)}, schema=schema), row_group_size=1 << 20)
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration-h", type=float, default=8.0)
    a = ap.parse_args()
    n = int(a.duration_h * 3600 * 1000) + 1
    with tempfile.TemporaryDirectory() as tmp:
        warm = Path(tmp) / "warm.parquet"  # numba's cache filled outside the timing
        subprocess.run([sys.executable, "-m", "gyrocompass", "simulate", "--sensor", "scc1300-d02", "--latitude",
                        "61.449", "--duration", "60s", "--out", str(warm)], check=True, capture_output=True)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "gyrocompass", "simulate", "--sensor", "scc1300-d02", "--latitude",
                        "61.449", "--duration", f"{a.duration_h:g}h", "--out", str(Path(tmp) / "sim.parquet")],
                       check=True, capture_output=True)
        t_sim = time.perf_counter() - t0
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", BASELINE, str(n), str(Path(tmp) / "np.parquet")], check=True)
        t_np = time.perf_counter() - t0
        print(json.dumps({"samples": n, "simulate_s": round(t_sim, 2), "numpy_draw_and_save_s": round(t_np, 2),
                          "ratio": round(t_sim / t_np, 2), "target_met": t_sim / t_np <= 3.0}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
