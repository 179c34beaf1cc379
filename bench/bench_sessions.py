"""A 3-day earth-rate session: manifest size, resume of the finished session, replay's memory.

    python bench/bench_sessions.py [--rate 20] [--days 3]

Records the session with the command a user runs, then times ``resume`` of the finished session
from process start, side by side with the bare start-up of the command (``gyrocompass --version``),
and measures the peak memory of ``replay`` (which recomputes every dwell from its samples) beside
that of the bare start-up.  Prints the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GC = [sys.executable, "-m", "gyrocompass"]


def _measured(args: list[str]) -> tuple[float, float]:
    """Wall time (s) from process start and peak RSS (MB) of one command, in a fresh parent."""
    code = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
            "r = subprocess.run(sys.argv[1:], capture_output=True); "
            "print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024, r.returncode)")
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=True).stdout.split()
    if out[2] != "0":
        raise SystemExit(f"{' '.join(args)} failed")
    return float(out[0]), float(out[1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--days", type=float, default=3.0)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "s"
        t0 = time.perf_counter()
        subprocess.run(GC + ["run", "earth-rate", "--rate", f"{a.rate:g}", "--duration", f"{a.days:g}d", "--session", str(d)],
                       check=True, capture_output=True)
        run_s = time.perf_counter() - t0
        lines = (d / "manifest.jsonl").read_bytes().splitlines()
        bare_t, bare_mb = min(_measured(GC + ["--version"]) for _ in range(3))
        resume_t, _ = min(_measured(GC + ["resume", str(d)]) for _ in range(3))
        replay_t, replay_mb = _measured(GC + ["replay", str(d)])
        seg_mb = sum(p.stat().st_size for p in (d / "segments").iterdir()) / 1e6
        print(json.dumps({
            "rate_hz": a.rate, "days": a.days, "steps": len(lines) - 2, "run_s": round(run_s, 1),
            "segments_mb": round(seg_mb, 1),
            "manifest_mb": round((d / "manifest.jsonl").stat().st_size / 1e6, 3),
            "largest_record_bytes": max(len(l) for l in lines[1:]),
            "start_up_s": round(bare_t, 2), "resume_finished_s": round(resume_t, 2),
            "resume_over_start_up": round(resume_t / bare_t, 2),
            "start_up_peak_mb": round(bare_mb), "replay_s": round(replay_t, 1), "replay_peak_mb": round(replay_mb),
        }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
