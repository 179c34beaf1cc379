"""What the user waits for: ``gyrocompass allan FILE.npy --json`` against a script that loads
the same file and calls ``allantools.oadev`` at octave taus, each timed from process start to
exit, in one run, with each process' own peak memory (``wait4``'s maxrss).

Targets (issue 14): at 1e8 samples at least 10 times faster, with at most a tenth of the peak
memory.  Several repetitions, alternating, so that the machine's load falls on both alike; the
ratio of the medians is printed.

    python bench/bench_allan_cli.py [--samples 1e8] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_allan import make_data  # noqa: E402

SCRIPT = """import sys
import allantools
import numpy as np
y = np.load(sys.argv[1])
taus, dev, _, _ = allantools.oadev(y, rate=float(sys.argv[2]), data_type="freq", taus="octave")
print(len(dev))
"""


def timed(argv: list[str]) -> tuple[float, float]:
    """Wall seconds from fork to exit, and peak RSS in MB, of one command."""
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # the child: silence its output, become the command
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.execvp(argv[0], argv)
    _, status, usage = os.wait4(pid, 0)
    elapsed = time.perf_counter() - t0
    if status != 0:
        raise SystemExit(f"{argv[0]} failed (status {status})")
    return elapsed, usage.ru_maxrss / 1024.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=float, default=1e8)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n = int(args.samples)
    tmp = Path(tempfile.mkdtemp(prefix="gyrocompass-bench-"))
    data = tmp / f"white_rw_{n}.npy"
    script = tmp / "allantools_oadev.py"
    script.write_text(SCRIPT)
    print(f"writing {n:.3g} samples to {data} ...", flush=True)
    make_data(data, n)
    gyro = [str(Path(sys.executable).with_name("gyrocompass")), "allan", str(data), "--rate", f"{args.rate:g}",
            "--units", "deg/s", "--json"]
    ref = [sys.executable, str(script), str(data), f"{args.rate:g}"]
    ours, theirs = [], []
    try:
        for k in range(args.repeat):
            ours.append(timed(gyro))
            theirs.append(timed(ref))
            print(f"  run {k + 1}: gyrocompass {ours[-1][0]:.2f} s {ours[-1][1]:.0f} MB | "
                  f"allantools script {theirs[-1][0]:.2f} s {theirs[-1][1]:.0f} MB", flush=True)
    finally:
        data.unlink(missing_ok=True)
        script.unlink(missing_ok=True)
        tmp.rmdir()
    t_ours, t_theirs = statistics.median(t for t, _ in ours), statistics.median(t for t, _ in theirs)
    m_ours, m_theirs = max(m for _, m in ours), max(m for _, m in theirs)
    print(f"{n:.3g} samples, from process start to exit (median of {args.repeat}):")
    print(f"  gyrocompass allan --json  {t_ours:7.2f} s  peak {m_ours:7.0f} MB")
    print(f"  allantools.oadev script   {t_theirs:7.2f} s  peak {m_theirs:7.0f} MB")
    print(f"  speed-up {t_theirs / t_ours:.1f}x (target >= 10)   memory {m_ours / m_theirs:.3f} of its (target <= 0.1)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
