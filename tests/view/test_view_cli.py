"""``gyrocompass view`` and ``run --view`` on bad input: one line and exit 2, before anything is served."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from gyrocompass.cli.main import main


def _one_line_error(capsys, argv):
    # the command a user runs, in a process of its own: a view that wrongly starts serving fails
    # on the timeout instead of hanging the suite
    r = subprocess.run([sys.executable, "-m", "gyrocompass", *argv], capture_output=True, text=True, timeout=120)
    err = r.stderr.strip()
    assert r.returncode == 2, (r.returncode, err)
    assert len(err.splitlines()) == 1 and err.startswith("gyrocompass: error: "), err
    return err


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    d = tmp_path_factory.mktemp("view") / "s"
    assert main(["--quiet", "run", "seek", "--rate", "20", "--duration", "1h", "--dwell", "3min", "--seed", "1",
                 "--session", str(d)]) == 0
    return d


def test_not_a_session(tmp_path, capsys):
    assert "no such session directory" in _one_line_error(capsys, ["view", str(tmp_path / "nothing")])
    (tmp_path / "empty").mkdir()
    assert "not a session" in _one_line_error(capsys, ["view", str(tmp_path / "empty")])


def test_a_damaged_session_is_its_damage_line(session, tmp_path, capsys):
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(session, bad)
    manifest = bad / "manifest.jsonl"
    lines = manifest.read_bytes().splitlines(keepends=True)
    assert b'"step":0,' in lines[1]
    lines[1] = lines[1].replace(b'"step":0,', b'"step":7,')
    manifest.write_bytes(b"".join(lines))
    err = _one_line_error(capsys, ["view", str(bad)])
    assert "damaged" in err or "step" in err


def test_a_port_in_use_and_a_host_that_cannot_be_bound(session, capsys):
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen(1)
    port = taken.getsockname()[1]
    try:
        err = _one_line_error(capsys, ["view", str(session), "--port", str(port)])
        assert f"--port {port}" in err and "in use" in err
        err = _one_line_error(capsys, ["run", "seek", "--rate", "25", "--duration", "1h", "--view", "--port", str(port),
                                       "--session", str(session.parent / "never")])
        assert "in use" in err and not (session.parent / "never").exists()  # refused before the run
    finally:
        taken.close()
    # TEST-NET-1 (RFC 5737): no machine has it
    assert "cannot listen there" in _one_line_error(capsys, ["view", str(session), "--host", "192.0.2.1"])
    assert "give --view too" in _one_line_error(capsys, ["run", "seek", "--port", "9000", "--session",
                                                         str(session.parent / "x")])


def test_a_finished_session_is_served_read_only(session):
    # a process of its own, as a user starts it; the snapshot and the page from the wheel's files
    proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", "view", str(session), "--port", "0"],
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        assert "view of" in line and "http://127.0.0.1:" in line, line
        url = line.split(" at ")[1].split()[0]
        snap = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                snap = json.load(urllib.request.urlopen(url + "snapshot", timeout=5))
                if snap.get("state") == "completed":
                    break
            except OSError:
                pass
            time.sleep(0.2)
        assert snap is not None and snap["state"] == "completed" and snap["protocol"] == "seek"
        done = json.loads((session / "manifest.jsonl").read_text().splitlines()[-1])["result"]
        assert snap["readout"]["value"] == done["heading_deg"] and snap["readout"]["final"] is True
        page = urllib.request.urlopen(url, timeout=5).read().decode()
        assert "uPlot.iife.min.js" in page and "<button" not in page and "<form" not in page  # nothing to press
        assert urllib.request.urlopen(url + "static/vendor/uPlot.iife.min.js", timeout=5).status == 200
        with pytest.raises(urllib.error.HTTPError):  # nothing takes a command
            urllib.request.urlopen(urllib.request.Request(url + "events", data=b"stop", method="POST"), timeout=5)
        report = urllib.request.urlopen(url + "report", timeout=120).read().decode()
        assert "gyrocompass report" in report
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.mark.slow
def test_montecarlo_view_fills_in_and_ends_on_the_campaigns_summary(tmp_path):
    out = tmp_path / "camp"
    proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", "montecarlo", "--runs", "300", "--chunk", "5",
                             "--workers", "1", "--duration", "4h", "--out", str(out), "--json", "--view", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = ""
    while "view of the campaign at" not in line:
        line = proc.stderr.readline()
        assert line, "montecarlo --view did not say where its view is"
    url = line.split(" at ")[1].split()[0]
    seen = []
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        try:
            snap = json.load(urllib.request.urlopen(url + "snapshot", timeout=5))
            seen.append(snap)
            if snap.get("state") == "completed":
                break
        except OSError:
            pass
        time.sleep(0.2)
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0
    summary = json.loads(stdout.strip().splitlines()[-1])
    final = seen[-1]
    assert final["state"] == "completed" and final["n_estimates"] == summary["runs"] == 300
    # the percentiles filled in as the chunks finished
    assert any(s.get("state") == "running" and 0 < s["n_estimates"] < 300 for s in seen), [s.get("n_estimates") for s in seen]
    best = summary["estimators"]["best"]
    assert final["readout"]["value"] == best["final_abs_error_p95_deg"]
    assert final["estimators"]["best"]["coverage_two_sigma"] == best["coverage_two_sigma"]
    curve = final["figures"][0]["data"]["estimators"]["best"]
    assert len(curve["t_s"]) > 10 and all(a <= b for a, b in zip(curve["t_s"], curve["t_s"][1:]))


def test_a_campaign_whose_definition_is_a_pipe_is_waited_for_not_read(tmp_path):
    """The campaign view read campaign.json whole: a named pipe there held its thread for ever."""
    from gyrocompass.view.campaign import CampaignFollower
    from tamper import fed_pipe

    (tmp_path / "steps").mkdir()
    (tmp_path / "finals").mkdir()
    with fed_pipe(tmp_path / "campaign.json", b"{}"):
        follower = CampaignFollower(tmp_path)
        assert follower.refresh()
    snap = follower.snapshot
    assert snap["state"] == "waiting" and "is not a regular file" in snap["message"], snap
