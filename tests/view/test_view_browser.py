"""The live view in a real headless Chromium, driven by Playwright: what a user sees while a run
goes on, after a reload, at the end, and that a viewer costs the run nothing."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def _chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no Chromium on this machine (make test installs Debian's chromium where it can: "
                "tools/ensure_chromium.sh)")


@pytest.fixture(scope="module")
def browser():
    # one browser for the module (its launch and Playwright's driver cost 2 to 3 CPU-s each
    # time); every test opens pages of its own
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=_chromium(), args=["--no-sandbox", "--disable-gpu"])
        try:
            yield b
        finally:
            b.close()


#: Simulated over real time for a viewed run: an 8-h seek in 24 s, whatever else the machine does
#: (a paced run uses a few seconds of CPU in them, so a loaded machine does not stretch it).
TIME_SCALE = 1200


def _start_run(session: Path, *, rate_hz: int = 100, hours: int = 8, view: bool = True) -> tuple[subprocess.Popen, str | None]:
    argv = [sys.executable, "-m", "gyrocompass", "--quiet", "run", "seek", "--rate", str(rate_hz), "--duration", f"{hours}h",
            "--seed", "11", "--session", str(session), "--json"]
    if view:
        argv += ["--view", "--port", "0", "--time-scale", str(TIME_SCALE)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if not view:
        return proc, None
    for _ in range(20):  # the line that says where to point the browser
        line = proc.stderr.readline()
        m = re.search(r"view of the run at (http://\S+/)", line)
        if m:
            return proc, m.group(1)
        if not line:
            break
    proc.kill()
    raise AssertionError("run --view did not say where its view is")


def _read(page) -> dict:
    return {"state": page.get_attribute("#state", "data-state"), "n": int(page.inner_text("#n-estimates") or 0),
            "drawn": int(page.get_attribute("#figures", "data-drawn") or 0),
            "value": page.inner_text("#readout-value"), "two_sigma": page.inner_text("#readout-two-sigma"),
            "event": int(page.get_attribute("#event-id", "data-id") or 0)}


def test_the_page_follows_the_run_catches_up_after_a_reload_and_ends_on_its_result(browser, tmp_path):
    # an 8-h seek paced to 24 s: long enough to watch it grow, on a loaded machine too
    proc, url = _start_run(tmp_path / "s")
    page = browser.new_page()
    try:
        page.goto(url)
        seen, reloaded = [], None
        deadline = time.monotonic() + 600  # what a user would wait for an 8-h simulated seek on a loaded machine
        while time.monotonic() < deadline:
            now = _read(page)
            seen.append(now)
            if now["state"] == "completed":
                break
            if reloaded is None and now["state"] == "running" and now["drawn"] >= 8:
                before = now
                page.reload()
                page.wait_for_function("Number(document.getElementById('event-id').dataset.id) > 0")
                after = _read(page)
                drawn_h = page.evaluate("charts['figure-0'].plot.data[0]")  # the times of the pairs drawn
                served = json.load(urllib.request.urlopen(url + "snapshot", timeout=10))
                reloaded = (before, after, drawn_h, served)
            time.sleep(0.3)
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 0, err[-2000:]
    result = json.loads(out.strip().splitlines()[-1])
    running = [s for s in seen if s["state"] == "running"]
    # the read-out and the plotted pairs grow while the run records its steps
    assert len({s["n"] for s in running}) >= 3 and len({s["drawn"] for s in running}) >= 3, running[-5:]
    assert all(b["n"] >= a["n"] and b["drawn"] >= a["drawn"] for a, b in zip(running, running[1:]))
    assert len({s["value"] for s in running}) >= 2
    # a reload mid-run catches up at once: every pair recorded so far is drawn again, none missing
    assert reloaded is not None, "the run ended before the page could be reloaded mid-run"
    before, after, drawn_h, served = reloaded
    assert after["drawn"] >= before["drawn"] and len(drawn_h) == after["drawn"]
    # every pair from the first on, none missing: what the reloaded page drew is the start of what
    # the server holds now (the run may have gone on meanwhile)
    est_h = [t / 3600.0 for t in served["figures"][0]["data"]["t_s"]]
    assert drawn_h == pytest.approx(est_h[: len(drawn_h)], abs=1e-9)
    # the finished page says what run --json says
    final = seen[-1]
    assert final["state"] == "completed"
    assert final["value"] == f"{result['heading_deg']:.2f}"
    assert final["two_sigma"] == f"{result['heading_two_sigma_deg']:.2f}"
    assert final["n"] == result["pairs"]


def _digests(session: Path) -> tuple[list[str], dict]:
    records = [json.loads(line) for line in (session / "manifest.jsonl").read_text().splitlines()]
    segments = [r["segment"]["sha256"] for r in records if r["type"] == "step"]
    end = next(r for r in reversed(records) if r["type"] == "end")
    return segments, end["result"]


def test_closing_the_browser_mid_run_leaves_the_session_as_an_unviewed_runs(browser, tmp_path):
    viewed, url = _start_run(tmp_path / "viewed")
    page = browser.new_page()
    page.goto(url)
    page.wait_for_function("Number(document.getElementById('n-estimates').textContent) >= 3", timeout=300_000)
    page.close()  # the viewer goes away mid-run
    plain, _ = _start_run(tmp_path / "plain", view=False)  # unpaced: pacing changes no recorded byte
    assert viewed.wait(timeout=600) == 0 and plain.wait(timeout=600) == 0
    seg_v, res_v = _digests(tmp_path / "viewed")
    seg_p, res_p = _digests(tmp_path / "plain")
    assert seg_v == seg_p and len(seg_v) > 10  # every recorded sample byte for byte
    assert res_v == res_p


@pytest.mark.parametrize("protocol,extra,figure", [
    ("earth-rate", ["--duration", "2h"], "Observable Earth rate"),
    ("sweep", ["--step", "30", "--span", "360", "--dwell", "1min"], "fitted sine"),
    ("characterize", ["--duration", "20min"], None),
])
def test_every_protocols_page_draws_without_a_script_error(browser, tmp_path, protocol, extra, figure):
    from gyrocompass.cli.main import main

    d = tmp_path / protocol
    assert main(["--quiet", "run", protocol, "--rate", "25", "--seed", "2", "--session", str(d), *extra]) == 0
    proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", "view", str(d), "--port", "0"],
                            stderr=subprocess.PIPE, text=True)
    try:
        url = re.search(r"(http://\S+/)", proc.stderr.readline()).group(1)
        page = browser.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        page.wait_for_function("document.getElementById('state').dataset.state === 'completed'", timeout=120_000)
        assert not errors, errors
        text = page.inner_text("body")
        assert protocol in page.inner_text("#protocol")
        if figure:
            assert figure in text and int(page.get_attribute("#figures", "data-drawn") or 0) > 0
        assert not page.is_hidden("#rate-panel") and not page.is_hidden("#stage-panel")
    finally:
        proc.terminate()
        proc.wait(timeout=30)
