"""The batched campaign engine (issue 23): the paper's 8-h seek with ``best``, every lab error on,
uniform random starts, from process start, on this 2-core machine.

    python bench/bench_batched.py [--runs 1000,10000] [--big 100000] [--dask-runs 0]

Prints, side by side in one run:

- (after a small campaign of each engine that fills numba's cache of compiled kernels, once per
  machine) ``gyrocompass montecarlo`` for each of ``--runs`` on the batched engine (the default) and, for
  the smallest, with ``--exact`` (every run through the live experiment's objects, one at a time):
  wall seconds from process start, the ratio, and whether the two summaries agree (the same runs:
  every figure to 1e-9);
- ``--big`` runs: wall seconds and the peak RSS of the command's process (``wait4``'s maxrss,
  which counts the largest of it and its workers);
- with ``--dask-runs N``: N runs on a local Dask cluster (a scheduler and two single-threaded
  worker processes started here on 127.0.0.1) and the same N on the process pool: wall seconds,
  the workers' own compute seconds, the scheduling overhead ``1 - compute / (2 x wall)`` (the
  share of two cores' wall time not spent on the runs: scheduling, transfers, the driver's
  writes, start-up), and whether the two summaries are identical.

Targets (issue 23): 1000 runs <= 1.5 s and 10 000 <= 5 s from process start; 100 000 <= 60 s with
the driver's peak RSS <= 500 MB; a million on Dask with the overhead <= 10 % and the summary
identical to the pool's.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_campaign_memory import timed  # noqa: E402

BASE = [sys.executable, "-m", "gyrocompass", "montecarlo", "--sensor", "scc1300-d02", "--latitude", "61.449",
        "--duration", "8h", "--dwell", "5min", "--initial-offset", "random", "--json"]


def run_json(argv: list[str]) -> tuple[float, dict]:
    """Wall seconds from process start and the command's JSON."""
    t0 = time.perf_counter()
    out = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if out.returncode:
        raise SystemExit(f"{argv} failed: {out.stderr}")
    return wall, json.loads(out.stdout)


def agree(a: dict, b: dict, rel: float = 1e-9) -> bool:
    """Whether two summaries hold the same figures (to ``rel``; the engine and compute time aside)."""
    ea, eb = a["estimators"]["best"], b["estimators"]["best"]
    for k, v in ea.items():
        w = eb.get(k)
        if isinstance(v, float) and math.isfinite(v):
            if not (isinstance(w, float) and abs(v - w) <= rel * max(abs(v), 1.0)):
                return False
        elif isinstance(v, dict):
            if json.dumps(v, sort_keys=True) != json.dumps(w, sort_keys=True) and not all(
                    (x is None and y is None) or (x is not None and y is not None and abs(x - y) <= rel * max(abs(x), 1.0))
                    for x, y in zip(v.values(), w.values())):
                return False
        elif v != w:
            return False
    return a["runs"] == b["runs"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def dask_cluster(tmp: Path) -> tuple[str, list[subprocess.Popen]]:
    """A scheduler and two single-threaded worker processes on 127.0.0.1."""
    port = free_port()
    # the workers' statistical profiler samples the running task's stack every 10 ms (holding the
    # GIL): a cluster that runs campaigns turns it off
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False",
           "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": os.environ.get("BENCH_DASK_PROFILE", "False")}
    bindir = Path(sys.executable).parent
    procs = [subprocess.Popen([str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp)]
    address = f"tcp://127.0.0.1:{port}"
    time.sleep(2.0)
    for _ in range(2):
        procs.append(subprocess.Popen([str(bindir / "dask"), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                       "--no-dashboard", "--memory-limit", "0"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, env=env, cwd=tmp))
    from distributed import Client

    with Client(address, timeout="30s") as c:
        c.wait_for_workers(2, timeout=60)
    return address, procs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="1000,10000")
    ap.add_argument("--big", type=int, default=100000)
    ap.add_argument("--dask-runs", type=int, default=0)
    a = ap.parse_args()
    figures: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        # once per machine the compiled kernels are built and cached (numba); not part of a run
        run_json(BASE + ["--runs", "4", "--duration", "1h", "--workers", "2", "--out", str(t / "warm")])
        run_json(BASE + ["--runs", "4", "--duration", "1h", "--workers", "2", "--exact", "--out", str(t / "warm-x")])
        sizes = [int(x) for x in a.runs.split(",") if x]
        for n in sizes:
            wall, got = run_json(BASE + ["--runs", str(n), "--workers", "2", "--out", str(t / f"b{n}")])
            figures[f"batched_{n}_s"] = round(wall, 2)
            print(f"{n:8d} runs, batched engine: {wall:7.2f} s from process start "
                  f"(workers' compute {got['compute_s']:.2f} s)", flush=True)
            if n == sizes[0]:
                wall_x, exact = run_json(BASE + ["--runs", str(n), "--workers", "2", "--exact", "--out", str(t / f"x{n}")])
                figures[f"exact_{n}_s"] = round(wall_x, 2)
                figures[f"exact_over_batched_{n}"] = round(wall_x / wall, 2)
                figures[f"same_summary_{n}"] = agree(got, exact)
                print(f"{n:8d} runs, --exact:         {wall_x:7.2f} s ({wall_x / wall:.1f} x the batched); "
                      f"the same summary: {figures[f'same_summary_{n}']}", flush=True)
        if a.big:
            wall, rss = timed(BASE + ["--runs", str(a.big), "--workers", "2", "--out", str(t / "big")])
            figures[f"batched_{a.big}_s"] = round(wall, 2)
            figures[f"peak_rss_{a.big}_mb"] = round(rss, 1)
            print(f"{a.big:8d} runs, batched engine: {wall:7.2f} s, peak RSS {rss:.0f} MB", flush=True)
        if a.dask_runs:
            n = a.dask_runs
            address, procs = dask_cluster(t)
            try:
                wall_d, on_dask = run_json(BASE + ["--runs", str(n), "--scheduler", address, "--out", str(t / "dask")])
            finally:
                for p in procs[::-1]:
                    p.terminate()
                for p in procs:
                    p.wait(timeout=30)
            wall_p, on_pool = run_json(BASE + ["--runs", str(n), "--workers", "2", "--out", str(t / "pool")])
            for name, wall, got in (("dask", wall_d, on_dask), ("pool", wall_p, on_pool)):
                over = 1.0 - got["compute_s"] / (2.0 * wall)
                figures[f"{name}_{n}_s"] = round(wall, 1)
                figures[f"{name}_{n}_compute_s"] = round(got["compute_s"], 1)
                figures[f"{name}_{n}_overhead"] = round(over, 4)
                print(f"{n:8d} runs on {name}: {wall:8.1f} s, workers' compute {got['compute_s']:.1f} s, overhead "
                      f"{100 * over:.1f} %", flush=True)
            same = {k: v for k, v in on_dask.items() if k not in ("engine", "compute_s")} == \
                {k: v for k, v in on_pool.items() if k not in ("engine", "compute_s")}
            figures[f"dask_summary_identical_to_pool_{n}"] = same
            print(f"the Dask summary is identical to the pool's: {same}", flush=True)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
