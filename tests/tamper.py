"""Helpers that damage a session as a careless copy or a careful attacker would."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path


def records(session: Path) -> list[dict]:
    """The manifest's records."""
    return [json.loads(l) for l in (session / "manifest.jsonl").read_bytes().splitlines()]


def write_records(session: Path, recs: list[dict], *, rechain: bool = True) -> None:
    """Write records back; with ``rechain`` the digest chain is made consistent again (the
    careful attacker), so only the checks beyond the chain can find what was changed."""
    prev = None
    lines = []
    for i, rec in enumerate(recs):
        if rechain:
            rec = {**rec, "prev": prev, "seq": i}
        line = json.dumps(rec, separators=(",", ":")).encode()
        prev = hashlib.sha256(line).hexdigest()
        lines.append(line)
    (session / "manifest.jsonl").write_bytes(b"\n".join(lines) + b"\n")


def digest(path: Path) -> str:
    """SHA-256 of a file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def tree_digest(d: Path) -> dict:
    """Every file (and link) of a directory with its digest: to show that nothing changed."""
    out = {}
    for p in sorted(d.rglob("*")):
        if p.is_symlink():
            out[str(p.relative_to(d))] = "link:" + str(p.readlink())
        elif p.is_file():
            out[str(p.relative_to(d))] = digest(p)
    return out
