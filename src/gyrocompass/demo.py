"""``make demo``: the main job, a simulated 8-hour closed-loop seek as in fig. 7 of the paper.

The paper's sensor (SCC1300-D02 preset) at 1 kHz on a simulated Velmex stage at 61.449 N, the
stage zero 90 deg off east, 5-minute dwells; the paper's EKF turns the axis toward east after
every reversal pair.  Prints the heading +- 2-sigma and the error, and writes the HTML report.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from gyrocompass.cli.main import main as cli_main

LATITUDE_DEG = 61.449  # Tampere, as in the paper


def run(out_dir: Path) -> int:
    """Run the demo into ``out_dir``; returns the exit code."""
    out_dir.mkdir(parents=True, exist_ok=True)
    session = out_dir / "demo-seek-session"
    if session.exists():
        shutil.rmtree(session)  # the demo's own previous run
    print("simulating an 8-hour closed-loop seek (scc1300-d02 at 1 kHz, 61.449 N, 90 deg off east) ...", flush=True)
    code = cli_main(["run", "seek", "--sensor", "scc1300-d02", "--latitude", str(LATITUDE_DEG), "--initial-offset", "90",
                     "--dwell", "5min", "--duration", "8h", "--seed", "1", "--session", str(session)])
    if code:
        return code
    report = out_dir / "demo-seek-report.html"
    code = cli_main(["report", str(session), "--out", str(report)])
    if code:
        return code
    print(f"paper (fig. 7): 2-sigma 4.03 deg after 8 h; open {report} for the figures")
    return 0


if __name__ == "__main__":
    sys.exit(run(Path("out")))
