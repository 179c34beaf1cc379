"""``make demo``: the main job, a simulated 8-hour seek, as in fig. 7 of the paper and beyond it.

The paper's sensor (SCC1300-D02 preset) at 1 kHz on a simulated Velmex stage at 61.449 N,
5-minute dwells, twice:

1. the paper's experiment: its EKF (``--estimator paper-ekf``) closes the loop from a start 90 deg
   off east that it is told about, as in fig. 7;
2. the default north finder (``best``) from a start nobody told it (the stage zero 137 deg from
   north, the stated prior at its default, east +- 45 deg, wrong by 47 deg).

Prints each heading +- 2-sigma with the true error, and writes an HTML report of each.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from gyrocompass.cli.main import main as cli_main

LATITUDE_DEG = 61.449  # Tampere, as in the paper
RUNS = (
    ("paper", "the paper's EKF, 90 deg off east (fig. 7)", ["--estimator", "paper-ekf", "--initial-offset", "90"]),
    ("best", "the default north finder from an unknown start (137 deg)", ["--true-heading", "137"]),
)


def run(out_dir: Path) -> int:
    """Run the demo into ``out_dir``; returns the exit code."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, what, args in RUNS:
        session = out_dir / f"demo-seek-{name}-session"
        if session.exists():
            shutil.rmtree(session)  # the demo's own previous run
        print(f"simulating an 8-hour seek: {what} (scc1300-d02 at 1 kHz, 61.449 N) ...", flush=True)
        code = cli_main(["run", "seek", "--sensor", "scc1300-d02", "--latitude", str(LATITUDE_DEG), "--dwell", "5min",
                         "--duration", "8h", "--seed", "1", *args, "--session", str(session)])
        if code:
            return code
        report = out_dir / f"demo-seek-{name}-report.html"
        code = cli_main(["report", str(session), "--out", str(report)])
        if code:
            return code
    print("paper (fig. 7): 2-sigma 4.03 deg after 8 h; open the reports in out/ for the figures")
    return 0


if __name__ == "__main__":
    sys.exit(run(Path("out")))
