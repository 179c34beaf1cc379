"""Sessions survive SIGKILL at random points, and damage is reported precisely, losing nothing."""

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from gyrocompass.cli.main import main

RUN = ["run", "seek", "--rate", "1000", "--duration", "3h", "--dwell", "3min", "--settle", "5s", "--seed", "3"]


def _cli(*args, timeout=300):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "gyrocompass", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def _segments(session: Path):
    man = [json.loads(l) for l in (session / "manifest.jsonl").read_text().splitlines()]
    steps = [r for r in man if r["type"] == "step"]
    tables = [pq.read_table(session / "segments" / r["segment"]["name"]) for r in steps]
    return (np.concatenate([t["time_s"].to_numpy() for t in tables]),
            np.concatenate([t["rate_deg_s"].to_numpy() for t in tables]))


@pytest.mark.slow
def test_sigkill_at_random_points_then_resume_ends_identically(tmp_path):
    ref = _cli(*RUN, "--session", str(tmp_path / "ref"), "--json")
    assert ref.returncode == 0, ref.stderr
    ref_doc = json.loads(ref.stdout.strip().splitlines()[-1])
    rng = random.Random(2026)
    sess = tmp_path / "killed"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # started with SIGINT ignored, as a background job of a script is: Ctrl-C must still stop the run
    proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", *RUN, "--session", str(sess), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    kills = 0
    while True:
        # kill at a random moment once the session exists (before that there is nothing to resume)
        deadline = time.time() + 60
        while proc.poll() is None and not (sess / "manifest.jsonl").exists() and time.time() < deadline:
            time.sleep(0.02)
        time.sleep(rng.uniform(0.2, 2.5))
        if proc.poll() is None and kills < 4:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            kills += 1
        else:
            out, err = proc.communicate(timeout=300)
            if proc.returncode not in (0, -signal.SIGKILL):
                pytest.fail(f"exit {proc.returncode}: {err.decode()}")
            if proc.returncode == 0 and out.strip():
                doc = json.loads(out.decode().strip().splitlines()[-1])
                if doc["status"] in ("completed", "already completed"):
                    break
        proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", "resume", str(sess), "--json"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    assert kills >= 1
    if doc["status"] == "already completed":
        doc = json.loads(_cli("resume", str(sess), "--json").stdout.strip().splitlines()[-1])
    assert doc["heading_deg"] == ref_doc["heading_deg"]
    assert doc["heading_two_sigma_deg"] == ref_doc["heading_two_sigma_deg"]
    t_ref, y_ref = _segments(tmp_path / "ref")
    t, y = _segments(sess)
    np.testing.assert_array_equal(t, t_ref)  # every sample is there, once, in order
    np.testing.assert_array_equal(y, y_ref)


@pytest.fixture
def small_session(tmp_path, capsys):
    d = tmp_path / "s"
    assert main(["run", "seek", "--rate", "20", "--duration", "40min", "--dwell", "2min", "--seed", "1",
                 "--session", str(d), "--json"]) == 0
    capsys.readouterr()
    return d


def _digest(d: Path) -> dict:
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("damage,match", [
    ("torn-line", "torn"),
    ("truncated-segment", "segments/000002.parquet"),
    ("missing-segment", "is missing"),
    ("bad-line", "line 2 is not a valid record"),
])
@pytest.mark.parametrize("command", ["resume", "replay", "report"])
def test_damage_is_reported_and_nothing_is_lost(small_session, tmp_path, capsys, damage, match, command):
    d = small_session
    man = d / "manifest.jsonl"
    if damage == "torn-line":
        data = man.read_bytes()
        man.write_bytes(data[:-25])
    elif damage == "truncated-segment":
        seg = d / "segments" / "000002.parquet"
        seg.write_bytes(seg.read_bytes()[:500])
    elif damage == "missing-segment":
        (d / "segments" / "000003.parquet").unlink()
    else:
        lines = man.read_bytes().split(b"\n")
        lines[1] = lines[1][:40]
        man.write_bytes(b"\n".join(lines))
    before = _digest(d)
    args = [command, str(d)] + (["--out", str(tmp_path / "r.html")] if command == "report" else [])
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert _digest(d) == before  # nothing rewritten, nothing dropped


def test_missing_manifest(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["replay", str(tmp_path / "empty")]) == 2
    assert "manifest.jsonl is missing" in capsys.readouterr().err


def test_set_aside_keeps_the_torn_bytes_and_continues(tmp_path, capsys):
    d = tmp_path / "s"
    assert main(["run", "seek", "--rate", "20", "--duration", "40min", "--dwell", "2min", "--seed", "1",
                 "--session", str(d), "--json"]) == 0
    ref = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    man = d / "manifest.jsonl"
    lines = man.read_bytes().split(b"\n")  # ..., last step, end, ''
    # the power fails while the last step record is being written: that line is torn
    keep = b"\n".join(lines[:-3]) + b"\n"
    torn = lines[-3][:30]
    man.write_bytes(keep + torn)
    assert main(["resume", str(d), "--set-aside", "--json"]) == 0
    out = capsys.readouterr()
    doc = json.loads(out.out.strip().splitlines()[-1])
    assert doc["heading_deg"] == pytest.approx(ref["heading_deg"], abs=1e-9)
    assert (d / "manifest.torn-1.set-aside").read_bytes() == torn


def test_ctrl_c_closes_the_session_as_interrupted_and_it_resumes(tmp_path):
    sess = tmp_path / "int"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # started with SIGINT ignored, as a background job of a script is: Ctrl-C must still stop the run
    proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", *RUN, "--session", str(sess), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    deadline = time.time() + 60
    while time.time() < deadline and not (sess / "segments" / "000003.parquet").exists():
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    man = [json.loads(l) for l in (sess / "manifest.jsonl").read_text().splitlines()]
    assert man[-1]["type"] == "end" and man[-1]["status"] == "interrupted"
    res = _cli("resume", str(sess), "--json")
    assert res.returncode == 0 and json.loads(res.stdout.strip().splitlines()[-1])["status"] == "completed"


def test_a_stage_that_stops_answering_fails_cleanly_keeping_the_data(tmp_path, capsys):
    rig = tmp_path / "slow.toml"
    rig.write_text('[rig]\nkind = "sim"\n[stage]\nspeed_deg_s = 0.05\naccel_deg_s2 = 0.05\n')
    d = tmp_path / "s"
    assert main(["run", "earth-rate", "--rig", str(rig), "--rate", "20", "--duration", "2h", "--dwell", "2min",
                 "--session", str(d)]) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("gyrocompass: warning:")]
    assert len(err) == 1 and "still moving after 600 s; stopped" in err[0]
    man = [json.loads(l) for l in (d / "manifest.jsonl").read_text().splitlines()]
    assert man[-1]["type"] == "end" and man[-1]["status"] == "failed"
    assert [r for r in man if r["type"] == "step"]  # the first dwell (no move needed) was kept
