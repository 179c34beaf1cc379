"""The campaign driver's memory against the number of runs: flat, because each chunk is reduced
to its summary where it ran, written, and let go (issue 23).

    python bench/bench_campaign_memory.py [--runs 500,5000] [--estimator paper-ekf]

Runs ``gyrocompass montecarlo`` (the paper's 8-h seek, every error term on, two workers) for each
number of runs, from process start, and prints the driver's peak RSS (``wait4``'s maxrss of the
command's own process; the workers are its children and not counted), the wall time and the
ratio of the largest campaign's peak to the smallest's.  Target: a ratio near 1 (the driver's
memory does not grow with the runs; before, it held every chunk's tables and read all runs back
for the summary: 388 MB at 10 000 runs).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path


def timed(argv: list[str]) -> tuple[float, float]:
    """Wall seconds and the peak RSS (MB) of the command's own process."""
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.execvp(argv[0], argv)
    _, status, usage = os.wait4(pid, 0)
    if status != 0:
        raise SystemExit(f"{argv} failed (status {status})")
    return time.perf_counter() - t0, usage.ru_maxrss / 1024.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="500,5000")
    ap.add_argument("--estimator", default="paper-ekf")
    a = ap.parse_args()
    figures: dict = {}
    for n in (int(x) for x in a.runs.split(",")):
        with tempfile.TemporaryDirectory() as tmp:
            argv = [sys.executable, "-m", "gyrocompass", "montecarlo", "--runs", str(n), "--estimator", a.estimator,
                    "--workers", "2", "--out", str(Path(tmp) / "mc"), "--json"]
            wall, rss = timed(argv)
        figures[f"runs_{n}"] = {"wall_s": round(wall, 2), "driver_peak_rss_mb": round(rss, 1)}
        print(f"{n:7d} runs: {wall:7.2f} s, driver peak RSS {rss:6.1f} MB", flush=True)
    peaks = [v["driver_peak_rss_mb"] for v in figures.values()]
    figures["peak_ratio_largest_to_smallest"] = round(peaks[-1] / peaks[0], 3)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
