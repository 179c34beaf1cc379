"""Run a command beside CPU hogs, as CI's loaded machines run the suite: ``make test-loaded``.

Starts ``--hogs`` processes that spin on a core each (``python3 -c "while True: pass"``), runs the
command, stops them, and prints the command's wall time and the CPU time it and its children
used.  The exit code is the command's.  Before and after, a fixed pure-Python loop (2e7
additions) is timed: this machine's speed drifts by half within an hour, and the same suite's
time moves with it, so a wall time means little without it.

    python tools/beside_hog.py [--hogs 1] -- COMMAND ...
"""

from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import time

PROBE = "s = 0\nfor i in range(20_000_000):\n    s += i\n"


def probe_s() -> float:
    """User CPU seconds of the fixed loop, in a process of its own."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    subprocess.run([sys.executable, "-c", PROBE], check=True)
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hogs", type=int, default=1, help="processes spinning beside the command [1]")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="the command, after --")
    args = ap.parse_args()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        ap.error("no command given (put it after --)")
    before = probe_s()
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(max(0, args.hogs))]
    usage0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    try:
        code = subprocess.run(command).returncode
    except KeyboardInterrupt:
        code = 130
    finally:
        wall = time.monotonic() - t0
        usage1 = resource.getrusage(resource.RUSAGE_CHILDREN)  # (the hogs are not reaped yet)
        for h in hogs:
            h.send_signal(signal.SIGKILL)
            h.wait()
    cpu = (usage1.ru_utime - usage0.ru_utime) + (usage1.ru_stime - usage0.ru_stime)
    after = probe_s()
    print(f"beside {len(hogs)} CPU hog(s) on {os.cpu_count()} cores: exit {code}, {wall:.0f} s "
          f"({int(wall // 60)}:{int(wall % 60):02d}), {cpu:.0f} CPU-s; the speed probe took {before:.2f} s "
          f"before and {after:.2f} s after", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
