"""Helpers that damage a session as a careless copy or a careful attacker would."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import threading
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


@contextlib.contextmanager
def fed_pipe(path: Path, data: bytes = b"not what was asked for\n"):
    """Put a named pipe at ``path`` for the block's length.  A feeder writes ``data`` into it each
    time a reader opens it, so that code that reads the pipe ends (on the wrong message, which the
    test then fails on) instead of waiting for ever; at the end the feeder is let go."""
    os.mkfifo(path)
    stop = threading.Event()

    def feed():
        while not stop.is_set():
            with contextlib.suppress(OSError), open(path, "wb") as fh:  # (waits for a reader)
                fh.write(data)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        yield path
    finally:
        stop.set()
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # the feeder's waiting open returns
        feeder.join(5)
        os.close(fd)
