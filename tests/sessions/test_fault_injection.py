"""A fault at every write point of a short session, then ``resume``: the session ends exactly as
the uninterrupted run, or one line says what to do and a second resume (or the hinted set-aside)
then continues exactly.

The store's ``os`` is replaced by a proxy that counts every write, fsync, rename and truncation
and, at the chosen one, fails as a full disk (a short write, then ``ENOSPC``), a file-size limit
(``EFBIG``), a failing ``fsync`` or ``rename`` (``EIO``) would, or as a kill: from that call on
nothing more reaches the disk (a write that is cut is left half written), as after SIGKILL or a
power loss.
"""

from __future__ import annotations

import errno
import json
import os
import signal
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import gyrocompass.sessions.store as store_module
from gyrocompass.cli.main import main

RUN = ["run", "seek", "--rate", "20", "--duration", "14min", "--dwell", "2min", "--settle", "5s", "--seed", "4"]
COUNTED = ("write", "fsync", "replace", "ftruncate")


class Killed(BaseException):
    """The process died here."""


class FaultyOS:
    """``os`` for the store, failing at call number ``at`` of the counted functions."""

    def __init__(self, at: int | None = None, kind: str = "") -> None:
        self.at, self.kind, self.calls, self.dead, self.log = at, kind, 0, False, []
        self.fds: list[int] = []

    def die(self) -> None:
        """What the OS does when a process dies: its files are closed and its locks released."""
        for fd in self.fds:
            try:
                os.close(fd)
            except OSError:
                pass

    def __getattr__(self, name):
        real = getattr(os, name)
        if name == "open":
            def opened(*args):
                fd = real(*args)
                self.fds.append(fd)
                return fd
            return opened
        if name not in COUNTED:
            return real

        def call(*args):
            if self.dead:
                raise Killed()
            i = self.calls
            self.calls += 1
            self.log.append(name)
            if i != self.at:
                return real(*args)
            if self.kind == "kill":
                self.dead = True
                if name == "write":  # cut in the middle: half the bytes reach the file
                    real(args[0], bytes(args[1])[: max(1, len(args[1]) // 2)])
                raise Killed()
            if self.kind == "short" and name == "write":
                self.at = i + 1  # the rest cannot be written: the disk is full
                self.kind = "enospc"
                return real(args[0], bytes(args[1])[: max(1, len(args[1]) // 2)])
            code = {"enospc": errno.ENOSPC, "efbig": errno.EFBIG}.get(self.kind, errno.EIO)
            raise OSError(code, os.strerror(code))

        return call


def _samples(session: Path):
    recs = [json.loads(l) for l in (session / "manifest.jsonl").read_text().splitlines()]
    tables = [pq.read_table(session / "segments" / r["segment"]["name"]) for r in recs if r["type"] == "step"]
    return np.concatenate([t["time_s"].to_numpy() for t in tables]), np.concatenate([t["rate_deg_s"].to_numpy() for t in tables])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref") / "s"
    counter = FaultyOS()
    mp = pytest.MonkeyPatch()
    mp.setattr(store_module, "os", counter)
    try:
        assert main(RUN + ["--session", str(d), "--json"]) == 0
    finally:
        mp.undo()
    assert len(counter.log) == N_POINTS, f"the run now has {len(counter.log)} write points: update N_POINTS"
    return d, counter.log


def _last_json(out: str) -> dict:
    return json.loads(out.strip().splitlines()[-1])


# every write point of the reference run (the lock, the header, six steps of a segment, a
# checkpoint and a record each, the end record), each with a kill and with the error its call
# can meet
N_POINTS = 66
POINTS = range(N_POINTS)


@pytest.mark.slow
@pytest.mark.parametrize("at", POINTS)
def test_a_fault_at_every_write_point_then_resume(reference, tmp_path, capsys, monkeypatch, at):
    ref_dir, log = reference
    ref = json.loads((ref_dir / "manifest.jsonl").read_text().splitlines()[-1])["result"]
    t_ref, y_ref = _samples(ref_dir)
    errors = {"write": ["short", "enospc", "efbig"], "fsync": ["eio"], "replace": ["eio"], "ftruncate": ["eio"]}[log[at]]
    for kind in ("kill", errors[at % len(errors)]):
        d = tmp_path / kind / "s"
        fault = FaultyOS(at, kind)
        monkeypatch.setattr(store_module, "os", fault)
        try:
            code = main(RUN + ["--session", str(d), "--json"])
        except Killed:
            code = None
            fault.die()
        monkeypatch.setattr(store_module, "os", os)
        # the error, apart from warnings (--rate 20 lowers the gyro's bandwidth, and says so)
        err = "\n".join(line for line in capsys.readouterr().err.strip().splitlines()
                         if not line.startswith("gyrocompass: warning:"))
        where = f"fault {kind} at {log[at]} #{at}"
        if code is not None:
            assert code == 2 and len(err.splitlines()) == 1, (where, err)
            assert ("manifest.jsonl" in err or "segment" in err or "checkpoint" in err or "cannot be created" in err), (where, err)
        if not d.exists() or not (d / "manifest.jsonl").exists():
            # the header never got written: nothing to resume, the directory is as it was
            assert code is None or not d.exists() or not any(d.iterdir()), where
            continue
        result = main(["resume", str(d), "--json"])
        out = capsys.readouterr()
        if result == 2:
            line = out.err.strip()
            assert len(line.splitlines()) == 1, (where, line)
            if "nothing was recorded" in line or "never written whole" in line:
                continue  # a torn header: said in one line
            assert "--set-aside" in line, (where, line)
            result = main(["resume", str(d), "--set-aside", "--json"])
            out = capsys.readouterr()
        assert result == 0, (where, out.err)
        doc = _last_json(out.out)
        assert doc["status"] in ("completed", "already completed"), where
        for key in ("heading_deg", "heading_two_sigma_deg", "pairs", "batch_gn_heading_deg"):
            assert doc[key] == ref[key], (where, key)
        t, y = _samples(d)
        np.testing.assert_array_equal(t, t_ref, err_msg=where)  # every sample there, once, in order
        np.testing.assert_array_equal(y, y_ref, err_msg=where)


def test_a_session_whose_empty_directories_were_lost_in_a_copy_resumes(reference, tmp_path, capsys, monkeypatch):
    ref_dir, log = reference
    d = tmp_path / "s"
    fault = FaultyOS(log.index("replace"), "kill")  # killed as the first segment is renamed into place
    monkeypatch.setattr(store_module, "os", fault)
    with pytest.raises(Killed):
        main(RUN + ["--session", str(d)])
    fault.die()
    monkeypatch.setattr(store_module, "os", os)
    import shutil

    for sub in ("segments", "checkpoints"):  # a copy that keeps only files
        shutil.rmtree(d / sub)
    capsys.readouterr()
    assert main(["resume", str(d), "--json"]) == 0
    doc = _last_json(capsys.readouterr().out)
    ref = json.loads((ref_dir / "manifest.jsonl").read_text().splitlines()[-1])["result"]
    assert doc["status"] == "completed" and doc["heading_deg"] == ref["heading_deg"]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_swallowed_where_it_landed_still_stops_the_run(signum):
    """A handler's exception raised inside a callback from C (numba's, llvmlite's) is printed as
    "Exception ignored" and lost; the run went on to 'completed'.  Here the signal lands inside
    code that swallows what it raises, as such a callback does: the run stops at its next step."""
    from gyrocompass import api

    spec = api.load_sensor("scc1300-d02").at_rate(20.0)
    rig = api.build_rig(api.SimRigConfig(sensor=spec, truth=api.Truth(latitude_deg=61.449, heading_of_zero_deg=10.0),
                                         seed=3))
    calls = {"n": 0}
    sleep = rig.clock.sleep

    def swallowing_sleep(s):
        calls["n"] += 1
        if calls["n"] == 5:
            try:
                signal.raise_signal(signum)
            except KeyboardInterrupt:  # Interrupted is one too
                pass  # "Exception ignored in: <llvmlite callback>"
        sleep(s)

    rig.clock.sleep = swallowing_sleep
    cfg = api.SeekConfig(latitude_deg=61.449, sensor=spec, dwell_s=120.0, duration_s=2 * 3600.0)
    ended = []
    with pytest.raises(KeyboardInterrupt):
        api.run_experiment(api.Seek(cfg), rig, [api.CallbackSink(lambda doc: ended.append(doc))])
    stop = [d for d in ended if type(d).__name__ == "RunStop"]
    assert stop and stop[0].status == "interrupted" and calls["n"] < 20
