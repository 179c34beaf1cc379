"""Monte-Carlo campaigns: the paper's 8-hour seek with 5-min dwells, every error term on.

    python bench/bench_montecarlo.py [--runs 10000] [--scaling-runs 2000] [--full-rate-runs 8]

Times, from process start, the command a user runs (``gyrocompass montecarlo``) for the paper's
seek (``--estimator paper-ekf``): ``--runs`` runs and 1000 runs on two workers; the same
``--scaling-runs`` on one worker and on two, side by side and alternated (the speed-up two workers
give); the full-rate simulator's time per run beside the dwell-mean simulator's; and 1000 runs of
the default estimator (``best``, the GLS fit of every dwell), which costs more per run.  Prints
the figures as JSON.
Targets (issue 13): 10 000 runs under 60 s, 1000 under 10 s, two workers at least 1.7 x one.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GC = [sys.executable, "-m", "gyrocompass", "montecarlo", "--protocol", "seek", "--sensor", "scc1300-d02",
      "--latitude", "61.449", "--duration", "8h", "--dwell", "5min", "--json"]


def timed(args: list[str], estimator: str = "paper-ekf") -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        out = subprocess.run(GC + ["--estimator", estimator] + args + ["--out", str(Path(tmp) / "mc")],
                             capture_output=True, text=True)
        elapsed = time.perf_counter() - t0
    if out.returncode:
        raise SystemExit(out.stderr)
    return elapsed, json.loads(out.stdout)


SPIN = "import time\nt = time.perf_counter()\ns = 0\nfor i in range(20_000_000):\n    s += i\nprint(time.perf_counter() - t)"


def _cpu_scaling() -> float:
    """How much faster two processes of pure Python finish than one after the other: this
    machine's own ceiling for the workers' speed-up."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", SPIN], check=True, capture_output=True)
    one = time.perf_counter() - t0
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", SPIN], stdout=subprocess.DEVNULL) for _ in range(2)]
    for p in procs:
        p.wait()
    return 2 * one / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10000)
    ap.add_argument("--scaling-runs", type=int, default=3000)
    ap.add_argument("--full-rate-runs", type=int, default=8)
    a = ap.parse_args()
    figures: dict = {}
    t1000, s1000 = timed(["--runs", "1000", "--workers", "2"])
    figures["runs_1000_two_workers_s"] = round(t1000, 2)
    tn, sn = timed(["--runs", str(a.runs), "--workers", "2"])
    figures[f"runs_{a.runs}_two_workers_s"] = round(tn, 2)
    e = sn["estimators"]["paper-ekf"]
    figures["paper_ekf_final_two_sigma_median_deg"] = round(e["final_two_sigma_median_deg"], 3)
    figures["paper_ekf_coverage_two_sigma"] = round(e["coverage_two_sigma"], 4)
    # side by side, each twice and alternated (the faster of two counts: this machine's speed wanders)
    ones, twos = [], []
    for _ in range(2):
        ones.append(timed(["--runs", str(a.scaling_runs), "--workers", "1"])[0])
        twos.append(timed(["--runs", str(a.scaling_runs), "--workers", "2"])[0])
    one, two = min(ones), min(twos)
    figures["scaling_runs"] = a.scaling_runs
    figures["one_worker_s"], figures["two_workers_s"] = round(one, 2), round(two, 2)
    figures["speed_up_two_over_one"] = round(one / two, 2)
    full, _ = timed(["--runs", str(a.full_rate_runs), "--workers", "2", "--full-rate", "--chunk", "1"])
    figures["full_rate_s_per_run"] = round(2 * full / a.full_rate_runs, 2)  # two workers: per run on one core
    figures["dwell_means_s_per_run"] = round(2 * two / a.scaling_runs, 4)
    tb, sb = timed(["--runs", "1000", "--workers", "2"], estimator="best")
    figures["best_runs_1000_two_workers_s"] = round(tb, 2)
    figures["best_final_two_sigma_median_deg"] = round(sb["estimators"]["best"]["final_two_sigma_median_deg"], 3)
    figures["best_coverage_two_sigma"] = round(sb["estimators"]["best"]["coverage_two_sigma"], 4)
    figures["cpu_scaling_pure_python"] = round(_cpu_scaling(), 2)
    figures["targets_met"] = bool(tn < 60 and t1000 < 10 and one / two >= 1.7)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
