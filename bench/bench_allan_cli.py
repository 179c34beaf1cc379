"""What the user waits for: ``gyrocompass allan FILE --json`` against a script that loads
the same file and calls ``allantools.oadev`` at octave taus, each timed from process start to
exit, in one run, with each process' own peak memory (``wait4``'s maxrss), for a ``.npy`` and
for a Parquet file of the same samples (one float64 column, row groups of 2**20 rows).

Targets (issues 14 and 24): at 1e8 samples at least 10 times faster, with at most a tenth of the
peak memory, on both.  Several repetitions, alternating, so that the machine's load falls on
both alike; the ratio of the medians is printed.

    python bench/bench_allan_cli.py [--samples 1e8] [--repeat 3] [--formats npy,parquet]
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
if sys.argv[1].endswith(".parquet"):
    import pyarrow.parquet as pq
    y = pq.read_table(sys.argv[1]).column(0).to_numpy()
else:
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


def to_parquet(npy: Path, out: Path) -> None:
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    y = np.load(npy, mmap_mode="r")
    with pq.ParquetWriter(out, pa.schema([("rate_deg_s", pa.float64())])) as w:
        for s in range(0, y.size, 1 << 20):
            w.write_table(pa.table({"rate_deg_s": np.asarray(y[s : s + (1 << 20)])}))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=float, default=1e8)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--formats", default="npy,parquet")
    args = ap.parse_args()
    n = int(args.samples)
    tmp = Path(tempfile.mkdtemp(prefix="gyrocompass-bench-"))
    npy = tmp / f"white_rw_{n}.npy"
    script = tmp / "allantools_oadev.py"
    script.write_text(SCRIPT)
    print(f"writing {n:.3g} samples to {npy} ...", flush=True)
    make_data(npy, n)
    files = {"npy": npy}
    if "parquet" in args.formats:
        files["parquet"] = tmp / f"white_rw_{n}.parquet"
        to_parquet(npy, files["parquet"])
    rows = []
    try:
        for fmt in args.formats.split(","):
            data = files[fmt]
            gyro = [str(Path(sys.executable).with_name("gyrocompass")), "allan", str(data), "--rate", f"{args.rate:g}",
                    "--units", "deg/s", "--json"]
            ref = [sys.executable, str(script), str(data), f"{args.rate:g}"]
            ours, theirs = [], []
            for k in range(args.repeat):
                ours.append(timed(gyro))
                theirs.append(timed(ref))
                print(f"  {fmt} run {k + 1}: gyrocompass {ours[-1][0]:.2f} s {ours[-1][1]:.0f} MB | "
                      f"allantools script {theirs[-1][0]:.2f} s {theirs[-1][1]:.0f} MB", flush=True)
            rows.append((fmt, ours, theirs))
    finally:
        for f in [*files.values(), script]:
            f.unlink(missing_ok=True)
        tmp.rmdir()
    print(f"{n:.3g} samples, from process start to exit (median of {args.repeat}):")
    for fmt, ours, theirs in rows:
        t_ours, t_theirs = statistics.median(t for t, _ in ours), statistics.median(t for t, _ in theirs)
        m_ours, m_theirs = max(m for _, m in ours), max(m for _, m in theirs)
        print(f"  {fmt:8s} gyrocompass allan --json  {t_ours:7.2f} s  peak {m_ours:7.0f} MB")
        print(f"  {fmt:8s} allantools.oadev script   {t_theirs:7.2f} s  peak {m_theirs:7.0f} MB")
        print(f"  {fmt:8s} speed-up {t_theirs / t_ours:.1f}x (target >= 10)   memory {m_ours / m_theirs:.3f} of its "
              "(target <= 0.1)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
