"""Records carry what a step added, so they do not grow with the run; nothing in a session is
ever executed: a crafted checkpoint is refused by every command that reads the session."""

import hashlib
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from gyrocompass.cli.main import main


@pytest.fixture(scope="module")
def eight_hours(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec") / "s"
    assert main(["run", "seek", "--rate", "20", "--duration", "8h", "--seed", "2", "--session", str(d)]) == 0
    return d


def test_step_records_stay_small_and_do_not_grow(eight_hours):
    lines = (eight_hours / "manifest.jsonl").read_bytes().splitlines()
    steps = [len(l) for l in lines if json.loads(l)["type"] == "step"]
    assert len(steps) > 80  # 8 h of 5-min dwells
    assert max(steps) < 2048
    # bytes per record against the step index: flat (before: 0.9 kB growing to 11 kB)
    slope = np.polyfit(np.arange(len(steps)), steps, 1)[0]
    assert abs(slope) < 1.0, slope
    assert np.mean(steps[-20:]) < np.mean(steps[:20]) + 64


class _Payload:
    """Unpickling this writes a marker file: proof that code from a session directory ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "ran"))


def _rechain(manifest: Path, step: int, digest: str) -> None:
    """Rewrite the manifest as a careful attacker would: the checkpoint's digest and the chain after it."""
    records = [json.loads(l) for l in manifest.read_bytes().splitlines()]
    prev = None
    out = []
    for rec in records:
        if rec["type"] == "step" and rec["step"] == step:
            rec["checkpoint"]["sha256"] = digest
        rec["prev"] = prev
        line = json.dumps(rec, separators=(",", ":")).encode()
        prev = hashlib.sha256(line).hexdigest()
        out.append(line)
    manifest.write_bytes(b"\n".join(out) + b"\n")


@pytest.mark.parametrize("rechain", [False, True], ids=["digest-mismatch", "digest-and-chain-rewritten"])
@pytest.mark.parametrize("command", ["resume", "replay", "report"])
def test_a_crafted_checkpoint_is_refused_and_nothing_runs(tmp_path, capsys, command, rechain):
    d = tmp_path / "s"
    assert main(["run", "seek", "--rate", "20", "--duration", "40min", "--dwell", "2min", "--seed", "1",
                 "--session", str(d)]) == 0
    man = d / "manifest.jsonl"
    lines = man.read_bytes().splitlines()
    man.write_bytes(b"\n".join(lines[:-1]) + b"\n")  # as if killed before the end: resume would continue
    last = [json.loads(l) for l in lines if json.loads(l)["type"] == "step"][-1]
    marker = tmp_path / "marker"
    blob = pickle.dumps(_Payload(marker))
    (d / "checkpoints" / last["checkpoint"]["name"]).write_bytes(blob)
    if rechain:
        _rechain(man, last["step"], hashlib.sha256(blob).hexdigest())
    capsys.readouterr()
    args = [command, str(d)] + (["--out", str(tmp_path / "r.html")] if command == "report" else [])
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "checkpoint" in err and "damaged" in err, err
    assert not marker.exists()
