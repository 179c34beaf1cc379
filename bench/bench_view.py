"""The live view over a whole run: flat memory, and no cost to the run.

    python bench/bench_view.py [--rate 100] [--hours 8] [--time-scale 600] [--repeats 3]

A simulated seek (8 h at 100 Hz) runs with ``--view`` while a headless Chromium (Playwright,
Debian's chromium) shows the page, and the same seek runs without a view, alternately,
``--repeats`` times.  Both run ``--time-scale`` times faster than real time (600: the 8 h in
48 s, as a lab's run would be watched, only faster; 0: as fast as the run computes, when an 8-h
seek at 100 Hz lasts about 2.5 s and is over before the page has loaded).  Printed as JSON:

- the view process's resident memory (VmRSS) and the page's JS heap (after a forced garbage
  collection, through the DevTools protocol) at the first reading past 1 h of the run and at
  its end, and their relative difference (the target: under 10 %);
- the runs' wall times from process start, viewed and not, and the ratio of their medians (the
  target: within 5 %);
- the runs' own CPU times (user + system of the run's process, from ``wait4``; the view is a
  process of its own and not in it), and the ratio of their medians: what watching costs the
  run itself, whatever the pace.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _rss_mb(pid: int | None) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except (OSError, TypeError):
        pass
    return float("nan")


def _view_pid(run_pid: int) -> int | None:
    try:
        for task in Path(f"/proc/{run_pid}/task").iterdir():
            for child in (task / "children").read_text().split():
                if b"view" in Path(f"/proc/{child}/cmdline").read_bytes():
                    return int(child)
    except OSError:
        pass
    return None


def _argv(session: Path, rate: float, hours: float, scale: float, view: bool) -> list[str]:
    out = [sys.executable, "-m", "gyrocompass", "--quiet", "run", "seek", "--rate", f"{rate:g}", "--duration",
           f"{hours:g}h", "--seed", "5", "--session", str(session), "--json"]
    out += ["--time-scale", f"{scale:g}"] if scale > 0 else []
    return out + (["--view", "--port", "0"] if view else [])


def _cpu_s(usage) -> float:
    return usage.ru_utime + usage.ru_stime


def _plain(session: Path, rate: float, hours: float, scale: float) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.Popen(_argv(session, rate, hours, scale, False), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"the unviewed run failed (exit {proc.returncode})")
    return {"wall_s": wall, "cpu_s": _cpu_s(usage)}


def _viewed(browser, session: Path, rate: float, hours: float, scale: float, every_s: float) -> dict:
    import threading

    page = browser.new_page()  # the tab is open before the run, as on a bench: only the page loads during it
    page.goto("about:blank")
    t0 = time.perf_counter()
    proc = subprocess.Popen(_argv(session, rate, hours, scale, True), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    end_at: list[float] = []
    usage: list = []

    def reap() -> None:
        _, status, use = os.wait4(proc.pid, 0)
        end_at.append(time.perf_counter())
        proc.returncode = os.waitstatus_to_exitcode(status)
        usage.append(use)

    threading.Thread(target=reap, daemon=True).start()
    url = None
    while url is None:
        line = proc.stderr.readline()
        if not line:
            raise SystemExit("run --view said nothing of its view")
        m = re.search(r"view of the run at (http://\S+/)", line)
        url = m.group(1) if m else None
    pid = None
    while pid is None and not end_at:
        pid = _view_pid(proc.pid)
    page.goto(url)
    cdp = page.context.new_cdp_session(page)
    def reading() -> dict:
        """The run's time and the page's state as the page shows them (cheap: no GC)."""
        elapsed = page.inner_text("#elapsed")
        h, m, s = (int(x) for x in elapsed.split(":")) if elapsed.count(":") == 2 else (0, 0, 0)
        return {"run_h": h + m / 60 + s / 3600, "state": page.get_attribute("#state", "data-state"),
                "received": int(page.get_attribute("body", "data-received") or 0)}

    def measured(now: dict) -> dict:
        """The memory figures, twice a run only (a forced garbage collection costs the run CPU)."""
        cdp.send("HeapProfiler.collectGarbage")
        heap = cdp.send("Runtime.getHeapUsage")["usedSize"] / 2**20
        return {**now, "view_rss_mb": _rss_mb(pid), "page_heap_mb": heap}

    at_1h = at_end = None
    readings = 0
    ended = None
    while True:
        try:
            now = reading()
        except Exception:  # the view ends after the run
            break
        readings += 1
        # past 1 h of the run, once the page has drawn a few snapshots (right after loading it
        # has drawn nothing yet, and its heap says nothing of a long run)
        if at_1h is None and now["run_h"] >= 1.0 and now["received"] >= 3 and now["state"] == "running":
            at_1h = measured(now)
        if now["state"] == "completed":
            at_end = measured(now)
            break
        if ended is None and end_at:
            ended = time.perf_counter()
        if ended is not None and time.perf_counter() - ended > 4.0:
            break
        time.sleep(every_s)
    proc.stderr.read()
    while not end_at:
        time.sleep(0.01)
    if proc.returncode != 0:
        raise SystemExit(f"the viewed run failed (exit {proc.returncode})")
    wall = end_at[0] - t0  # the run's command from its start to its exit
    page.close()
    return {"wall_s": wall, "cpu_s": _cpu_s(usage[0]), "at_1h": at_1h, "at_end": at_end, "n_samples": readings}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--hours", type=float, default=8.0)
    ap.add_argument("--time-scale", type=float, default=600.0,
                    help="Simulated over real time (0: as fast as the run computes).")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--every", type=float, default=1.0, help="Seconds between readings of the page and the view.")
    a = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("no chromium: bash tools/ensure_chromium.sh installs Debian's")
    from playwright.sync_api import sync_playwright

    plain, viewed = [], []
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
        _plain(Path(tmp) / "warm", a.rate, 1.0, 0.0)  # numba's cache and the page cache, once
        for k in range(a.repeats):
            plain.append(_plain(Path(tmp) / f"plain{k}", a.rate, a.hours, a.time_scale))
            viewed.append(_viewed(browser, Path(tmp) / f"viewed{k}", a.rate, a.hours, a.time_scale, a.every))
        browser.close()
    # the memory of the last run that could be read at 1 h (a short run may end before its page
    # has drawn three snapshots past 1 h)
    last = next((v for v in reversed(viewed) if v["at_1h"] and v["at_end"]), viewed[-1])
    rel = {}
    for key in ("view_rss_mb", "page_heap_mb"):
        if last["at_1h"] and last["at_end"]:
            x0, x1 = last["at_1h"][key], last["at_end"][key]
            rel[key] = (x1 - x0) / x0
        else:
            rel[key] = None
    med = lambda runs, key: statistics.median(r[key] for r in runs)  # noqa: E731
    out = {"rate_hz": a.rate, "hours": a.hours, "time_scale": a.time_scale or None, "repeats": a.repeats,
           "wall_s_plain": [r["wall_s"] for r in plain], "wall_s_viewed": [v["wall_s"] for v in viewed],
           "wall_ratio_viewed_to_plain": med(viewed, "wall_s") / med(plain, "wall_s"),
           "cpu_s_plain": [r["cpu_s"] for r in plain], "cpu_s_viewed": [v["cpu_s"] for v in viewed],
           "cpu_ratio_viewed_to_plain": med(viewed, "cpu_s") / med(plain, "cpu_s"),
           "memory_at_1h": last["at_1h"], "memory_at_end": last["at_end"],
           "memory_relative_change": rel, "page_readings": last["n_samples"]}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
