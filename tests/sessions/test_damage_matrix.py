"""Every kind of damage a lab meets, against every command that reads a session: exit 2, one
line that says what is wrong, and the session byte for byte as it was."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import pytest

from gyrocompass.cli.main import main
from tamper import digest, fed_pipe, records, tree_digest, write_records

RUN = ["run", "seek", "--rate", "20", "--duration", "40min", "--dwell", "2min", "--settle", "5s"]


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    base = tmp_path_factory.mktemp("orig")
    for name, seed in (("a", "1"), ("b", "2")):
        assert main(RUN + ["--seed", seed, "--session", str(base / name)]) == 0
    return base


def _interrupted(d: Path) -> None:
    """Drop the end record, as a kill would: resume then has something to continue."""
    recs = records(d)
    write_records(d, recs[:-1], rechain=False)


def _flip(path: Path, at: float = 0.5) -> None:
    data = bytearray(path.read_bytes())
    i = int(len(data) * at)
    data[i] ^= 0x01
    path.write_bytes(bytes(data))


def _edit_step(d: Path, k: int, fn, rechain: bool = True) -> None:
    recs = records(d)
    steps = [i for i, r in enumerate(recs) if r["type"] == "step"]
    fn(recs[steps[k]])
    write_records(d, recs, rechain=rechain)


def _last_checkpoint(d: Path) -> Path:
    return d / "checkpoints" / [r for r in records(d) if r["type"] == "step"][-1]["checkpoint"]["name"]


def _set_checkpoint(d: Path, doc_or_bytes) -> None:
    path = _last_checkpoint(d)
    data = doc_or_bytes if isinstance(doc_or_bytes, bytes) else json.dumps(doc_or_bytes).encode()
    path.write_bytes(data)
    _edit_step(d, -1, lambda r: r["checkpoint"].update(sha256=digest(path)))


def _huge_generator_state(doc):
    """The checkpoint with its first random generator's state set to 2**400 (crafted: no
    generator has one; it was an OverflowError)."""
    def walk(x):
        if isinstance(x, dict):
            if "bit_generator" in x:
                x["state"]["state"] = 2**400
                return True
            return any(walk(v) for v in x.values())
        if isinstance(x, list):
            return any(walk(v) for v in x)
        return False

    assert walk(doc)
    return doc


DAMAGE = {
    # a step line twice, two lines swapped, a line of another session: the chain breaks there
    "duplicated-line": (lambda d, b: write_records(d, records(d)[:4] + [records(d)[3]] + records(d)[4:], rechain=False), "out of order"),
    "swapped-lines": (lambda d, b: write_records(d, records(d)[:3] + [records(d)[4], records(d)[3]] + records(d)[5:], rechain=False), "out of order"),
    "foreign-end": (lambda d, b: write_records(d, records(d) + [records(b)[-1]], rechain=False), "not to this one"),
    "foreign-line-rechained": (lambda d, b: write_records(d, records(d) + [records(b)[-1]]), "not to this one"),
    "foreign-segment": (lambda d, b: shutil.copy(b / "segments" / "000003.parquet", d / "segments" / "000003.parquet"), "not the one its record names"),
    "foreign-checkpoint": (lambda d, b: shutil.copy(_last_checkpoint(b), _last_checkpoint(d)), "checkpoint"),
    "foreign-checkpoint-rechained": (lambda d, b: _set_checkpoint(d, _last_checkpoint(b).read_bytes()), "does not belong"),
    "flipped-byte-segment": (lambda d, b: _flip(d / "segments" / "000002.parquet"), "not the one its record names"),
    "flipped-byte-manifest": (lambda d, b: _flip(d / "manifest.jsonl", 0.3), "line"),
    "edited-dwell-mean": (lambda d, b: _edit_step(d, 2, lambda r: r["dwells"][0].update(rate_deg_s=1.0), rechain=False), "digest chain"),
    "path-outside": (lambda d, b: _edit_step(d, 2, lambda r: r["segment"].update(name="../../x.parquet")), "plain segment name"),
    "absolute-path": (lambda d, b: _edit_step(d, 2, lambda r: r["segment"].update(name="/etc/passwd")), "plain segment name"),
    "segment-is-a-number": (lambda d, b: _edit_step(d, 2, lambda r: r.update(segment=5)), "plain segment name"),
    "step-as-text": (lambda d, b: _edit_step(d, 2, lambda r: r.update(step="2")), "where step 2 belongs"),
    "symlinked-segments": (lambda d, b: (shutil.move(d / "segments", d.parent / f"{d.name}-segs"),
                                         os.symlink(d.parent / f"{d.name}-segs", d / "segments")), "symbolic link"),
    "symlinked-segment": (lambda d, b: (os.replace(d / "segments" / "000001.parquet", d.parent / "elsewhere.parquet"),
                                        os.symlink(d.parent / "elsewhere.parquet", d / "segments" / "000001.parquet")), "symbolic link"),
    "missing-segment": (lambda d, b: (d / "segments" / "000003.parquet").unlink(), "is missing"),
    # told by its length, before it is read (a huge file put there was hashed whole)
    "grown-segment": (lambda d, b: os.truncate(d / "segments" / "000002.parquet", 1 << 20), "bytes, recorded"),
    "zero-byte-checkpoint": (lambda d, b: _last_checkpoint(d).write_bytes(b""), "checkpoint"),
    "truncated-checkpoint": (lambda d, b: _last_checkpoint(d).write_bytes(_last_checkpoint(d).read_bytes()[:100]), "checkpoint"),
    "nan-in-state-rechained": (lambda d, b: _set_checkpoint(d, {**json.loads(_last_checkpoint(d).read_text()),
                                                               "experiment": {**json.loads(_last_checkpoint(d).read_text())["experiment"], "t0_s": math.nan}}),
                               "cannot be used"),
    "header-without-config": (lambda d, b: write_records(d, [{k: v for k, v in records(d)[0].items() if k != "config"}] + records(d)[1:]), "header cannot be used"),
    "unknown-experiment": (lambda d, b: write_records(d, [{**records(d)[0], "experiment": "spin"}] + records(d)[1:]), "header cannot be used"),
    "old-schema": (lambda d, b: write_records(d, [{**records(d)[0], "schema_version": 1}] + records(d)[1:]), "schema_version"),
    "header-only-type": (lambda d, b: (d / "manifest.jsonl").write_text('{"type":"header"}\n'), "schema_version"),
    "torn-header": (lambda d, b: (d / "manifest.jsonl").write_bytes((d / "manifest.jsonl").read_bytes()[:50]), "torn"),
}


def _interrupted_copy(originals: Path, tmp_path: Path) -> Path:
    """A copy of session a, its end record dropped."""
    d = tmp_path / "a"
    shutil.copytree(originals / "a", d, symlinks=True)
    _interrupted(d)
    return d


def _argv(command: str, d: Path, tmp_path: Path) -> list[str]:
    return [command, str(d)] + (["--out", str(tmp_path / "r.html")] if command == "report" else [])


@pytest.mark.parametrize("damage", list(DAMAGE))
@pytest.mark.parametrize("command", ["resume", "replay", "report"])
def test_damage_is_refused_in_one_line_and_nothing_changes(originals, tmp_path, capsys, damage, command):
    d = _interrupted_copy(originals, tmp_path)
    edit, match = DAMAGE[damage]
    edit(d, originals / "b")
    before = tree_digest(d)
    assert main(_argv(command, d, tmp_path)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err and "Traceback" not in err, err
    assert tree_digest(d) == before
    assert not (tmp_path / "r.html").exists()


PIPES = {  # a session's file replaced by a named pipe: each was read, and waited on, for ever
    "manifest": lambda d: d / "manifest.jsonl",
    "segment": lambda d: d / "segments" / "000002.parquet",
    "checkpoint": _last_checkpoint,
}


@pytest.mark.parametrize("which", list(PIPES))
@pytest.mark.parametrize("command", ["resume", "replay", "report"])
def test_a_pipe_in_place_of_a_sessions_file_is_one_line(originals, tmp_path, capsys, which, command):
    d = _interrupted_copy(originals, tmp_path)
    path = PIPES[which](d)
    path.unlink()
    with fed_pipe(path):
        before = tree_digest(d)
        assert main(_argv(command, d, tmp_path)) == 2
        err = capsys.readouterr().err.strip()
        assert tree_digest(d) == before
    assert len(err.splitlines()) == 1 and "is not a regular file" in err, err
    assert not (tmp_path / "r.html").exists()


def test_a_pipe_as_the_sessions_lock_is_one_line(originals, tmp_path, capsys):
    d = _interrupted_copy(originals, tmp_path)
    lock = d / "session.lock"
    lock.unlink(missing_ok=True)
    with fed_pipe(lock):
        assert main(["resume", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "session.lock is not a regular file" in err, err


@pytest.mark.parametrize("damage", ["flipped-byte-segment", "missing-segment", "foreign-segment"])
def test_resume_of_a_completed_session_checks_its_files_too(originals, tmp_path, capsys, damage):
    """resume of a finished session said 'already completed' with exit 0 after a flipped byte,
    where replay and report refused it."""
    d = tmp_path / "a"
    shutil.copytree(originals / "a", d, symlinks=True)
    edit, match = DAMAGE[damage]
    edit(d, originals / "b")
    before = tree_digest(d)
    assert main(["resume", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    assert tree_digest(d) == before


def test_a_crafted_generator_state_in_a_checkpoint_is_one_line(originals, tmp_path, capsys):
    """Only resume reads checkpoints: a random generator's state of 2**400 there (rechained, so the
    digests agree) was an OverflowError; it is damage, one line, nothing changed."""
    d = tmp_path / "a"
    shutil.copytree(originals / "a", d, symlinks=True)
    _interrupted(d)
    _set_checkpoint(d, _huge_generator_state(json.loads(_last_checkpoint(d).read_text())))
    before = tree_digest(d)
    assert main(["resume", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot be used" in err and "Traceback" not in err, err
    assert tree_digest(d) == before
