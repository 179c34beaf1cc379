"""One writer at a time, readers that say "running", and stop signals handled as Ctrl-C is."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gyrocompass.cli.main import main
from gyrocompass.sessions.store import SessionStore
from tamper import records

RUN = ["run", "seek", "--rate", "1000", "--duration", "1h", "--dwell", "3min", "--settle", "5s", "--seed", "3"]


def _gc(*args):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "gyrocompass", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _has_whole_step(session: Path, step: int) -> bool:
    """Whether the manifest holds the record of ``step``, its line ended."""
    try:
        text = (session / "manifest.jsonl").read_bytes()
    except FileNotFoundError:
        return False
    return any(b'"type":"step"' in line and f'"step":{step},'.encode() in line for line in text.split(b"\n")[:-1])


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """A session killed (SIGKILL) a few steps in: most of its work is left for a resume."""
    d = tmp_path_factory.mktemp("lock") / "s"
    proc = _gc(*RUN[:4], "--duration", "24h", *RUN[6:], "--session", str(d))
    deadline = time.time() + 60
    # killed once step 2's record is whole in the manifest: a kill right after its segment file
    # appears can land inside that record's line (a torn tail, which resume mends, but which these
    # tests do not set out to make: once, beside a CPU hog, the fixture read it half written)
    while time.time() < deadline and not _has_whole_step(d, 2):
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert records(d)[-1]["type"] == "step"
    return d


def _interrupted_copy(src: Path, dst: Path) -> None:
    import shutil

    shutil.copytree(src, dst)


@pytest.mark.slow
def test_two_resumes_started_together_one_runs_the_other_names_the_holder(killed, tmp_path):
    for trial in range(2):
        d = tmp_path / f"t{trial}"
        _interrupted_copy(killed, d)
        before = len(records(d))
        procs = [_gc("resume", str(d), "--json") for _ in range(2)]
        deadline = time.time() + 120
        while time.time() < deadline and all(p.poll() is None for p in procs):
            time.sleep(0.01)
        loser = next(i for i, p in enumerate(procs) if p.poll() is not None)
        winner = procs[1 - loser]
        err = procs[loser].communicate(timeout=60)[1].strip()
        assert procs[loser].returncode == 2, err
        assert len(err.splitlines()) == 1 and f"in use by process {winner.pid}" in err, err
        assert winner.poll() is None  # the other one is at work
        # once it has said so in the session (a signal before that finds nothing begun: the
        # process ends and the session is as it was, which the loser's refusal already showed)
        while (time.time() < deadline and winner.poll() is None
               and (d / "manifest.jsonl").read_bytes().count(b"\n") == before):  # whole lines only
            time.sleep(0.01)
        winner.send_signal(signal.SIGTERM)
        winner.communicate(timeout=60)
        added = records(d)[before:]
        # stopped by the signal, or (on a loaded machine the signal can come after the last
        # step) completed: either way said in the end record, and the exit code matches it
        status = added[-1]["status"]
        assert (status, winner.returncode) in (("interrupted", 128 + signal.SIGTERM), ("completed", 0)), status
        assert [r["type"] for r in added if r["type"] != "step"] == ["resume", "end"]  # the loser wrote nothing


@pytest.mark.slow
def test_readers_call_a_session_with_a_writer_running(killed, tmp_path, capsys):
    d = tmp_path / "r"
    _interrupted_copy(killed, d)
    proc = _gc("resume", str(d), "--json")
    deadline = time.time() + 60
    while time.time() < deadline and SessionStore(d).running_pid() != str(proc.pid):
        time.sleep(0.005)
    assert main(["report", str(d), "--out", str(tmp_path / "r.html")]) == 0
    status = json.loads((tmp_path / "r.json").read_text())["status"]
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode in (0, 128 + signal.SIGTERM)  # it may have finished while the report was written
    assert status == f"running (process {proc.pid})"


@pytest.mark.slow
@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP", "SIGQUIT"])
def test_stop_signals_stop_the_run_record_it_and_it_resumes(tmp_path, signame):
    d = tmp_path / "s"
    proc = _gc(*RUN, "--session", str(d), "--json")
    deadline = time.time() + 60
    while time.time() < deadline and not (d / "segments" / "000003.parquet").exists():
        time.sleep(0.02)
    signum = getattr(signal, signame)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, err
    assert len(err.strip().splitlines()) == 1 and f"signal {signum}" in err
    end = records(d)[-1]
    assert end["type"] == "end" and end["status"] == "interrupted" and signame in end["message"]
    res = _gc("resume", str(d), "--json")
    out, err = res.communicate(timeout=300)
    assert res.returncode == 0 and json.loads(out.strip().splitlines()[-1])["status"] == "completed", err


class _SignalOn:
    """A lossy sink that sends this process a SIGTERM when it receives a document of one kind."""

    critical = False
    wants_checkpoints = False
    wants_status = False

    def __init__(self, kind: type) -> None:
        self.kind, self.docs = kind, []

    def __call__(self, doc) -> None:
        self.docs.append(doc)
        if isinstance(doc, self.kind):
            os.kill(os.getpid(), signal.SIGTERM)


@pytest.mark.parametrize("when", ["start", "end"])
def test_a_stop_signal_as_a_run_starts_or_ends_still_gives_its_end_record(when):
    # the two edges of a run: just after its first record (the handlers must already stand) and
    # while its end record goes out (the end is said whole, the signal changes nothing)
    from gyrocompass.devices.sim.sim_rig import SimRig, SimRigConfig
    from gyrocompass.devices.sim.world import Truth
    from gyrocompass.experiments.registry import experiment_class
    from gyrocompass.experiments.earth_rate import EarthRateConfig
    from gyrocompass.io.sensor_files import load_sensor
    from gyrocompass.sessions.documents import RunStart, RunStop
    from gyrocompass.sessions.runner import Interrupted, run_experiment

    spec = load_sensor("scc1300-d02").with_changes(sample_rate_hz=20.0, bandwidth_hz=10.0)
    config = EarthRateConfig(latitude_deg=61.449, sensor=spec, dwell_s=60.0, settle_s=5.0, duration_s=600.0,
                             known_heading_deg=0.0)
    rig = SimRigConfig(sensor=spec, truth=Truth(61.449, 0.0))
    sink = _SignalOn(RunStart if when == "start" else RunStop)
    fallback = signal.signal(signal.SIGTERM, lambda *_: sink.docs.append("killed"))  # a regression must not end pytest
    try:
        if when == "start":
            with pytest.raises(Interrupted):
                run_experiment(experiment_class("earth-rate")(config), SimRig(rig), [sink])
        else:
            outcome = run_experiment(experiment_class("earth-rate")(config), SimRig(rig), [sink])
            assert outcome.status == "completed"
    finally:
        signal.signal(signal.SIGTERM, fallback)
    assert "killed" not in sink.docs  # the runner's handlers, not the default action, took the signal
    stops = [d for d in sink.docs if isinstance(d, RunStop)]
    assert len(stops) == 1 and stops[0].status == ("interrupted" if when == "start" else "completed")


def test_a_stop_signal_while_the_stage_homes_stops_it(tmp_path, monkeypatch):
    # homing comes before the session's first record (a real stage can take a minute): a SIGTERM
    # then must still tell the stage to stop and end in one line, not leave it running
    from gyrocompass.devices.sim.sim_rig import SimRig, SimRigConfig
    from gyrocompass.devices.sim.world import Truth
    from gyrocompass.experiments.earth_rate import EarthRateConfig
    from gyrocompass.experiments.registry import experiment_class
    from gyrocompass.io.sensor_files import load_sensor
    from gyrocompass.sessions import runner

    spec = load_sensor("scc1300-d02").with_changes(sample_rate_hz=20.0, bandwidth_hz=10.0)
    rig_config = SimRigConfig(sensor=spec, truth=Truth(61.449, 0.0))
    rig = SimRig(rig_config)
    stops = []
    monkeypatch.setattr(rig, "prepare", lambda **_: os.kill(os.getpid(), signal.SIGTERM))
    monkeypatch.setattr(rig.stage, "stop", lambda: stops.append("stop"))
    monkeypatch.setattr(runner, "build_rig", lambda _config, **_: rig)
    config = EarthRateConfig(latitude_deg=61.449, sensor=spec, dwell_s=60.0, settle_s=5.0, duration_s=600.0,
                             known_heading_deg=0.0)
    fallback = signal.signal(signal.SIGTERM, lambda *_: stops.append("killed"))  # a regression must not end pytest
    try:
        with pytest.raises(runner.Interrupted):
            runner.run_session(experiment_class("earth-rate")(config), rig_config, tmp_path / "s")
    finally:
        signal.signal(signal.SIGTERM, fallback)
    assert stops == ["stop"]
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").iterdir())  # nothing begun, nothing written


@pytest.mark.parametrize("content", [b'{"type": "header", "schema_ver', b"\x00\x01garbage"])
def test_a_refused_resume_leaves_the_directory_as_it_found_it(tmp_path, capsys, content):
    # a session whose header was never written whole (power lost in the first write), without
    # the lock file a run leaves: resume refuses in one line and makes nothing there
    d = tmp_path / "s"
    d.mkdir()
    (d / "manifest.jsonl").write_bytes(content)
    before = sorted(p.name for p in d.iterdir())
    assert main(["resume", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gyrocompass: error:")
    assert sorted(p.name for p in d.iterdir()) == before
