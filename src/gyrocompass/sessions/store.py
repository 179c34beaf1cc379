"""A session on disk: an append-only, hash-chained manifest, raw rows in Parquet segments, and
explicit checkpoints.

Layout of a session directory::

    manifest.jsonl            one JSON record a line, each written whole and fsync'd before going on
    session.lock              the writer's lock (an OS file lock) and its process id
    segments/NNNNNN.parquet   the raw rows of step NNNNNN (every sample and temperature reading)
    checkpoints/NNNNNN.json   the experiment's and the rig's states after step NNNNNN (plain JSON)

Every record carries the session's id, its sequence number and the SHA-256 of the line before
it, so a record that is duplicated, reordered, foreign or altered breaks the chain where it
stands.  A step record names its segment and its checkpoint with their SHA-256 digests, so a
segment or checkpoint copied from elsewhere, or with a flipped byte, is found.  Names are plain
file names inside the session; nothing outside it is read or written, no symbolic link is
followed, and nothing in it is ever executed: checkpoints are plain JSON.

Order of the writes of a step: the segment, then the checkpoint (each to a ``.partial`` name,
fsync'd, renamed), then the step record; only once the record is durable is the previous
checkpoint removed.  Every write is checked; a short write or a failed fsync stops the run with
one line naming the file, and the manifest is cut back to its last whole record.  After any
failure at any byte, :meth:`SessionStore.check` either finds a session that resumes exactly
or says in one line what is wrong.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import re
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from gyrocompass.core.errors import GyrocompassError
from gyrocompass.sessions import MANIFEST
from gyrocompass.core.records.samples import FEW_VALUED_COLUMNS, GRID_COLUMNS, STEP_COLUMNS
from gyrocompass.sessions.documents import EndStatus
from gyrocompass.sessions.signals import stop_signals_deferred

SCHEMA_VERSION = 2
LOCK = "session.lock"
SEGMENTS = "segments"
CHECKPOINTS = "checkpoints"
SEGMENT_SCHEMA = pa.schema([(name, pa.from_numpy_dtype(np.dtype(dtype))) for name, dtype in STEP_COLUMNS])
_DICTIONARY_COLUMNS = [name for name in SEGMENT_SCHEMA.names if name in FEW_VALUED_COLUMNS]
_SPLIT_COLUMNS = [name for name in SEGMENT_SCHEMA.names if name in GRID_COLUMNS]
RECORD_TYPES = ("header", "step", "resume", "end")
_SEGMENT_NAME = re.compile(r"^[0-9]{6}\.parquet$")
_CHECKPOINT_NAME = re.compile(r"^[0-9]{6}\.json$")


class SessionError(GyrocompassError):
    """A session directory that cannot be used as asked."""


class SessionDamage(SessionError):
    """Damage found in a session directory; ``problems`` lists every finding, one line each."""

    def __init__(self, directory: Path, problems: list[str]) -> None:
        self.problems = problems
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        super().__init__(f"session {directory} is damaged: {problems[0]}{more}")


class SessionBusy(SessionError):
    """Another process holds the session's lock."""


def sha256_bytes(data: bytes) -> str:
    """Hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file, read in 1 MiB pieces, without following a symbolic link."""
    h = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    with os.fdopen(fd, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _lock_holder(fd: int) -> str:
    """The process id that holds the lock on ``fd``'s file: from the kernel's lock table where it
    has one (Linux ``/proc/locks``), else as the holder wrote it into the file."""
    st = os.fstat(fd)
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    try:
        with open("/proc/locks", encoding="ascii", errors="replace") as fh:
            for line in fh:
                parts = line.split()
                if len(parts) >= 6 and parts[1] == "FLOCK" and parts[5] == key:
                    return parts[4]
    except OSError:
        pass
    return os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "unknown"


def _write_all(fd: int, data: bytes) -> None:
    """Write every byte or raise: ``os.write`` may write less than asked (a full disk, a quota)."""
    view = memoryview(data)
    done = 0
    while done < len(data):
        n = os.write(fd, view[done:])
        if n <= 0:
            raise OSError(errno.ENOSPC, "no byte could be written")
        done += n


def _write_file_atomically(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".partial")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    try:
        _write_all(fd, data)
        os.fsync(fd)
    except Exception:  # an error frees the space; a kill leaves the .partial, which a resume sets aside
        os.close(fd)
        tmp.unlink(missing_ok=True)
        raise
    os.close(fd)
    os.replace(tmp, path)
    _fsync_dir(path.parent)


@dataclass
class ManifestScan:
    """What the manifest holds: its whole records (with their line bytes), a torn tail, problems."""

    records: list[dict[str, Any]]
    lines: list[bytes]
    torn_tail: bytes = b""
    torn_line: int = 0
    problems: list[str] = field(default_factory=list)

    @property
    def torn_problem(self) -> str | None:
        """The torn last line, said in one line (None when the manifest ends cleanly)."""
        if not self.torn_tail:
            return None
        return f"{MANIFEST} line {self.torn_line} is torn: {len(self.torn_tail)} bytes without an end of line"

    @property
    def header(self) -> dict[str, Any] | None:
        """The header record, if the manifest begins with one."""
        return self.records[0] if self.records and self.records[0].get("type") == "header" else None


@dataclass
class SessionRecords:
    """A checked session's records: the header, the steps in order, the last end record."""

    header: dict[str, Any]
    steps: list[dict[str, Any]]
    end: dict[str, Any] | None
    records: list[dict[str, Any]]


class SessionStore:
    """Read, check and append to one session directory (see the module notes)."""

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.dir = Path(directory)
        self.manifest_path = self.dir / MANIFEST
        self.segments_dir = self.dir / SEGMENTS
        self.checkpoints_dir = self.dir / CHECKPOINTS
        self._fd: int | None = None
        self._lock_fd: int | None = None
        self._lock_made = False  # whether acquire_lock made the lock file
        self._marked = False  # whether this process wrote itself into it (and so wrote, or will)
        self._session: str | None = None
        self._seq = 0
        self._prev: str | None = None
        self._size = 0

    # ------------------------------------------------------------------ locking
    def acquire_lock(self) -> None:
        """Take the session's exclusive lock for the whole run or resume.

        Raises
        ------
        SessionBusy
            When another process holds it (the message names its process id).
        """
        path = self.dir / LOCK
        if path.is_symlink():
            raise SessionError(f"session {self.dir}: {LOCK} is a symbolic link; refusing to follow it")
        if path.exists() and not path.is_file():
            raise SessionError(f"session {self.dir}: {LOCK} is not a regular file (a device, a pipe or a socket); "
                               "a session's lock is one")
        try:  # made here (not left by a run), a refused command takes it away again
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
            self._lock_made = True
        except FileExistsError:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
            self._lock_made = False
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _lock_holder(fd)
            os.close(fd)
            raise SessionBusy(f"session {self.dir} is in use by process {holder}; wait for it to end") from None
        self._lock_fd = fd

    def mark_lock_holder(self) -> None:
        """Write this process's id into the lock file, once the session was found usable (before,
        a refused command leaves the file as it was)."""
        if self._lock_fd is not None:
            self._marked = True
            os.ftruncate(self._lock_fd, 0)
            os.pwrite(self._lock_fd, f"{os.getpid()}\n".encode(), 0)

    def running_pid(self) -> str | None:
        """The process id of a writer holding the lock now, or None (readers never lock)."""
        path = self.dir / LOCK
        if not path.is_file() or path.is_symlink():
            return None
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return _lock_holder(fd)
            fcntl.flock(fd, fcntl.LOCK_UN)
            return None
        finally:
            os.close(fd)

    def release_lock(self, *, refused: bool = False) -> None:
        """Give the lock back (closing releases it).  A command ``refused`` before it wrote
        anything removes the lock file it made itself, leaving the directory as it found it."""
        if self._lock_fd is not None:
            if refused and self._lock_made and not self._marked:
                (self.dir / LOCK).unlink(missing_ok=True)  # still held: nobody else can be using it
            os.close(self._lock_fd)
            self._lock_fd = None

    # ------------------------------------------------------------------ creating
    @staticmethod
    def check_new(directory: str | os.PathLike[str]) -> Path:
        """``directory`` as a Path, if a new session may be made there: nothing there yet, or an
        empty directory (SessionError in one line otherwise)."""
        if not str(directory).strip():
            raise SessionError("the session's directory is an empty path: name one")
        d = Path(directory)
        if d.is_symlink():
            raise SessionError(f"session {d} is a symbolic link; give a real directory")
        if d.exists() and not d.is_dir():
            raise SessionError(f"session {d} exists and is not a directory; choose another --session")
        if d.exists() and any(d.iterdir()):
            raise SessionError(f"session {d} already exists and is not empty; resume it or choose another --session")
        return d

    @classmethod
    def create(cls, directory: str | os.PathLike[str], header: dict[str, Any]) -> SessionStore:
        """A new session with its header written; the lock is held until :meth:`close`.

        Raises
        ------
        SessionError
            If the directory exists and holds anything, or cannot be created.
        """
        d = cls.check_new(directory)
        made = not d.exists()
        store = cls(d)
        try:
            d.mkdir(parents=True, exist_ok=True)
            store.acquire_lock()
            store.mark_lock_holder()
            store._session = uuid.uuid4().hex
            store.append({"type": "header", "schema_version": SCHEMA_VERSION, **header})
            store._make_dirs()
            _fsync_dir(d)
        except (OSError, SessionError) as exc:
            # nothing was recorded: leave the directory as it was, so the same run can start again
            store.close()
            try:
                for name in (MANIFEST, LOCK):
                    (d / name).unlink(missing_ok=True)
                for sub in (SEGMENTS, CHECKPOINTS):
                    if (d / sub).is_dir() and not (d / sub).is_symlink():
                        (d / sub).rmdir()
                if made and d.is_dir():
                    d.rmdir()
            except OSError:
                pass  # what could not be made cannot be taken back either: the reason below is the one to tell
            if isinstance(exc, SessionError):
                raise
            raise SessionError(f"session {d} cannot be created ({_reason(exc)})") from None
        return store

    def _make_dirs(self) -> None:
        for sub in (self.segments_dir, self.checkpoints_dir):
            if sub.is_symlink():
                raise SessionError(f"session {self.dir}: {sub.name}/ is a symbolic link; refusing to write through it")
            sub.mkdir(exist_ok=True)

    # ------------------------------------------------------------------ appending
    def _open_for_append(self, scan: ManifestScan) -> None:
        header = scan.header
        assert header is not None
        self._session = header["session"]
        self._seq = len(scan.records)
        self._prev = sha256_bytes(scan.lines[-1])
        self._size = self.manifest_path.stat().st_size

    def append(self, record: dict[str, Any]) -> None:
        """Append one record, chained to the one before, and make it durable before returning.

        Raises
        ------
        SessionError
            If it cannot be written whole (the manifest is then cut back to its last record).
        """
        full = {**record, "session": self._session, "seq": self._seq, "prev": self._prev, "wall_time": time.time()}
        line = json.dumps(full, allow_nan=True, separators=(",", ":")).encode()
        if self._fd is None:
            self._fd = os.open(self.manifest_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW, 0o644)
            self._size = os.fstat(self._fd).st_size
        # a stop signal (Ctrl-C, SIGTERM) waits until the line is down and counted: an interrupt
        # between the write and the bookkeeping would chain the next record to the wrong one
        with stop_signals_deferred():
            try:
                _write_all(self._fd, line + b"\n")
                os.fsync(self._fd)
            except OSError as exc:
                try:  # leave no torn line behind: the last whole record stays the last line
                    os.ftruncate(self._fd, self._size)
                    os.fsync(self._fd)
                except OSError:
                    pass
                raise SessionError(f"cannot write {self.manifest_path} ({_reason(exc)}); the run stops, everything "
                                   "recorded before is kept: fix the cause and resume the session") from None
            self._size += len(line) + 1
            self._seq += 1
            self._prev = sha256_bytes(line)

    def close(self) -> None:
        """Close the manifest and release the lock."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        self.release_lock()

    def write_segment(self, step: int, columns: dict[str, np.ndarray]) -> dict[str, Any]:
        """Write a step's rows under a temporary name, fsync, rename; returns its description
        (name, rows, SHA-256) for the step record.

        Raises
        ------
        SessionError
            If the segment exists already or cannot be written whole.
        """
        name = f"{step:06d}.parquet"
        path = self.segments_dir / name
        if path.exists() or path.is_symlink():
            raise SessionError(f"segment {path} exists already; nothing recorded is rewritten")
        table = pa.table({k: columns[k] for k in SEGMENT_SCHEMA.names}, schema=SEGMENT_SCHEMA)
        sink = pa.BufferOutputStream()
        # no column statistics: nothing reads a segment by its row groups' min and max, and
        # computing them took about a third of the write (15 against 24 ms for 330 000 rows)
        pq.write_table(table, sink, compression="zstd", use_dictionary=_DICTIONARY_COLUMNS,
                       use_byte_stream_split=_SPLIT_COLUMNS, write_statistics=False)
        data = sink.getvalue().to_pybytes()
        try:
            _write_file_atomically(path, data)
        except OSError as exc:
            raise SessionError(f"cannot write segment {path} ({_reason(exc)}); the run stops, everything recorded "
                               "before is kept: fix the cause and resume the session") from None
        return {"name": name, "rows": int(table.num_rows), "bytes": len(data), "sha256": sha256_bytes(data)}

    def write_checkpoint(self, step: int, state: dict[str, Any]) -> dict[str, Any]:
        """Write the states after a step (plain JSON); returns its name and SHA-256.

        Raises
        ------
        SessionError
            If it cannot be written whole.
        """
        name = f"{step:06d}.json"
        path = self.checkpoints_dir / name
        doc = {"schema_version": SCHEMA_VERSION, "session": self._session, "step": step, **state}
        data = json.dumps(doc, allow_nan=True, separators=(",", ":")).encode()
        try:
            if path.exists() and not path.is_symlink():
                path.unlink()  # left by a step whose record never got written: not part of the session
            _write_file_atomically(path, data)
        except OSError as exc:
            raise SessionError(f"cannot write checkpoint {path} ({_reason(exc)}); the run stops, everything recorded "
                               "before is kept: fix the cause and resume the session") from None
        return {"name": name, "sha256": sha256_bytes(data)}

    def drop_checkpoints_before(self, step: int) -> None:
        """Remove the checkpoints of steps before ``step`` (once ``step``'s record is durable)."""
        for p in self.checkpoints_dir.glob("*.json"):
            if _CHECKPOINT_NAME.match(p.name) and int(p.name[:6]) < step and not p.is_symlink():
                try:
                    p.unlink()
                except OSError:
                    pass  # an old checkpoint left behind harms nothing

    # ------------------------------------------------------------------ reading and checking
    def scan_manifest(self) -> ManifestScan:
        """The manifest's records and every problem of its lines and of their chain (reads only).

        Raises
        ------
        SessionError
            If the directory or its manifest does not exist.
        """
        if not self.dir.is_dir():
            raise SessionError(f"session {self.dir}: no such directory")
        if self.manifest_path.is_symlink():
            raise SessionError(f"session {self.dir}: {MANIFEST} is a symbolic link; refusing to follow it")
        if not self.manifest_path.exists():
            raise SessionError(f"session {self.dir}: {MANIFEST} is missing; this is not a session (or it was deleted)")
        if not self.manifest_path.is_file():  # (a pipe would be read for ever)
            raise SessionError(f"session {self.dir}: {MANIFEST} is not a regular file (a device, a pipe or a socket); "
                               "this is not a session")
        data = self.manifest_path.read_bytes()
        lines = data.split(b"\n")
        tail = lines.pop()  # after the last newline: empty when the file ends cleanly
        scan = ManifestScan([], [])
        if tail:
            scan.torn_tail, scan.torn_line = tail, len(lines) + 1
        for i, raw in enumerate(lines, start=1):
            try:
                rec = json.loads(raw)
                if not isinstance(rec, dict) or rec.get("type") not in RECORD_TYPES:
                    raise ValueError("not a record")
            except (ValueError, RecursionError):
                scan.problems.append(f"{MANIFEST} line {i} is not a valid record ({len(raw)} bytes)")
                return scan
            scan.records.append(rec)
            scan.lines.append(raw)
        if not scan.records:
            if not scan.torn_tail:
                scan.problems.append(f"{MANIFEST} is empty: the session has no header")
            return scan
        self._check_chain(scan)
        return scan

    @staticmethod
    def _check_chain(scan: ManifestScan) -> None:
        header = scan.records[0]
        if header.get("type") != "header":
            scan.problems.append(f"{MANIFEST} does not begin with a header record")
            return
        if header.get("schema_version") != SCHEMA_VERSION:
            scan.problems.append(f"{MANIFEST} has schema_version {header.get('schema_version')!r}; this version of "
                                 f"gyrocompass reads sessions of schema {SCHEMA_VERSION}")
            return
        sid = header.get("session")
        if not isinstance(sid, str) or not re.fullmatch(r"[0-9a-f]{32}", sid):
            scan.problems.append(f"{MANIFEST} line 1: the header has no valid session id")
            return
        next_step = 0
        ended: str | None = None
        for i, rec in enumerate(scan.records, start=1):
            where = f"{MANIFEST} line {i}"
            if rec.get("session") != sid:
                scan.problems.append(f"{where} belongs to session {str(rec.get('session'))[:12]}..., not to this one "
                                     f"({sid[:12]}...)")
                return
            if rec.get("seq") != i - 1:
                scan.problems.append(f"{where} is record {rec.get('seq')!r} where record {i - 1} belongs: a record "
                                     "is missing, duplicated or out of order")
                return
            prev = None if i == 1 else sha256_bytes(scan.lines[i - 2])
            if rec.get("prev") != prev:
                scan.problems.append(f"{where} does not follow line {i - 1} (the digest chain breaks: a line before "
                                     "it was altered, removed or inserted)")
                return
            kind = rec["type"]
            if i > 1 and kind == "header":
                scan.problems.append(f"{where} is a second header")
                return
            if ended == EndStatus.COMPLETED:
                scan.problems.append(f"{where} follows the end record of a completed session")
                return
            if kind == "step":
                if ended is not None:
                    scan.problems.append(f"{where} is a step after an end record without a resume record")
                    return
                if rec.get("step") != next_step or isinstance(rec.get("step"), bool):
                    scan.problems.append(f"{where} records step {rec.get('step')!r} where step {next_step} belongs")
                    return
                problem = _check_step_fields(rec)
                if problem:
                    scan.problems.append(f"{where} (step {next_step}): {problem}")
                    return
                next_step += 1
            elif kind == "end":
                ended = rec.get("status") if isinstance(rec.get("status"), str) else EndStatus.FAILED
            elif kind == "resume":
                if rec.get("from_step") != next_step:
                    scan.problems.append(f"{where}: a resume from step {rec.get('from_step')!r} after step "
                                         f"{next_step - 1}")
                    return
                ended = None

    def check(self, *, segments: str = "digest") -> tuple[SessionRecords, list[str], list[str]]:
        """The session's records, its problems (damage) and its notes (crash leftovers that harm
        nothing and that a resume sets aside).  Reads only.

        Parameters
        ----------
        segments : str
            How the segments are checked against their records: ``digest`` (SHA-256, reads every
            segment), ``size`` (their byte counts only, for what needs no sample) or ``none``.
        """
        scan = self.scan_manifest()
        problems = list(scan.problems)
        if scan.torn_problem:
            problems.append(scan.torn_problem)
        notes: list[str] = []
        records = scan.records
        header = scan.header or {}
        steps = [r for r in records if r.get("type") == "step"] if not scan.problems else []
        if not scan.problems:
            for sub in (self.segments_dir, self.checkpoints_dir):
                if sub.is_symlink():
                    problems.append(f"{sub.name}/ is a symbolic link: a session's files never lie outside it")
            if segments != "none":
                for rec in steps:
                    seg = rec["segment"]
                    problem = self._check_file(self.segments_dir / seg["name"], seg["sha256"],
                                               f"segment {SEGMENTS}/{seg['name']}",
                                               size=seg["bytes"], digest=segments == "digest")
                    if problem:
                        problems.append(f"{problem} (step {rec['step']})")
            notes = self._leftovers(steps)
            if steps and not problems:
                try:
                    self.load_checkpoint(steps[-1], session=header.get("session"))
                except SessionDamage as exc:
                    problems += exc.problems
        ends = [r for r in records if r.get("type") == "end"]
        # an end record counts only when nothing but steps of a later resume follows it
        last_end = ends[-1] if ends and records[-1] is ends[-1] else None
        if isinstance(header.get("session"), str):  # what this store appends belongs to that session
            self._session = header["session"]
        return SessionRecords(header, steps, last_end, records), problems, notes

    def _leftover_paths(self, steps: list[dict[str, Any]]) -> list[Path]:
        referenced = {r["segment"]["name"] for r in steps}
        last = int(steps[-1]["checkpoint"]["name"][:6]) if steps else -1
        out: list[Path] = []
        if self.segments_dir.is_dir() and not self.segments_dir.is_symlink():
            out += [p for p in sorted(self.segments_dir.iterdir())
                    if p.name.endswith(".partial") or (_SEGMENT_NAME.match(p.name) and p.name not in referenced)]
        if self.checkpoints_dir.is_dir() and not self.checkpoints_dir.is_symlink():
            out += [p for p in sorted(self.checkpoints_dir.iterdir())
                    if p.name.endswith(".partial") or (_CHECKPOINT_NAME.match(p.name) and int(p.name[:6]) > last)]
        return out

    def _leftovers(self, steps: list[dict[str, Any]]) -> list[str]:
        notes = []
        for p in self._leftover_paths(steps):
            rel = p.relative_to(self.dir)
            if p.name.endswith(".partial"):
                notes.append(f"{rel} is an unfinished file of an interrupted step")
            else:
                notes.append(f"{rel} has no step record: its step was interrupted before the record")
        return notes

    def _check_file(self, path: Path, sha256: str, what: str, *, size: int | None = None, digest: bool = True) -> str | None:
        """What is wrong with a session's file (None: nothing): its byte count, where the record
        has one, then (``digest``) its SHA-256; a file of another length is told without reading
        it (a huge one put there was hashed whole first)."""
        if path.is_symlink():
            return f"{what} is a symbolic link"
        if not path.exists():
            return f"{what} is missing"
        if not path.is_file():  # (a pipe would be read for ever)
            return f"{what} is not a regular file (a device, a pipe or a socket)"
        if size is not None:
            actual_size = path.stat().st_size
            if actual_size != size and digest:
                return (f"{what} is not the one its record names ({actual_size} bytes, recorded {size}): "
                        "altered, truncated or copied from elsewhere")
            if actual_size != size:
                return f"{what} holds {actual_size} bytes; its record says {size}: truncated or replaced"
            if not digest:
                return None
        try:
            actual = sha256_file(path)
        except OSError as exc:
            return f"{what} cannot be read ({_reason(exc)})"
        if actual != sha256:
            return (f"{what} is not the one its record names (SHA-256 {actual[:12]}..., recorded {sha256[:12]}...): "
                    "altered, truncated or copied from elsewhere")
        return None

    def load_checkpoint(self, record: dict[str, Any], *, session: str | None = None) -> dict[str, Any]:
        """The checkpoint a step record names, checked against its digest, session and step
        (a plain JSON document: nothing in it is executed).

        Raises
        ------
        SessionDamage
            If it is missing, altered, foreign or not a checkpoint.
        """
        ck = record["checkpoint"]
        path = self.checkpoints_dir / ck["name"]
        what = f"checkpoint {CHECKPOINTS}/{ck['name']}"
        problem = self._check_file(path, ck["sha256"], what)
        if problem:
            raise SessionDamage(self.dir, [problem + " (the last step's state; the session cannot continue without it)"])
        try:
            doc = json.loads(path.read_bytes())
        except (ValueError, RecursionError):
            raise SessionDamage(self.dir, [f"{what} is not a JSON checkpoint"]) from None
        header_sid = session or self._session
        if (not isinstance(doc, dict) or doc.get("schema_version") != SCHEMA_VERSION or doc.get("step") != record["step"]
                or (header_sid is not None and doc.get("session") != header_sid)):
            raise SessionDamage(self.dir, [f"{what} does not belong to step {record['step']} of this session"])
        return doc

    def set_aside(self, scan: ManifestScan, *, torn: bool) -> list[str]:
        """Move crash leftovers (and, with ``torn``, a torn last manifest line) to ``*.set-aside``
        files, which keeps them; returns what was moved."""
        done: list[str] = []
        if torn and scan.torn_tail:
            k = 1
            while (self.dir / f"manifest.torn-{k}.set-aside").exists():
                k += 1
            aside = self.dir / f"manifest.torn-{k}.set-aside"
            _write_file_atomically(aside, scan.torn_tail)
            size = self.manifest_path.stat().st_size
            with open(self.manifest_path, "r+b") as fh:
                fh.truncate(size - len(scan.torn_tail))
                os.fsync(fh.fileno())
            done.append(f"torn line {scan.torn_line} ({len(scan.torn_tail)} bytes) moved to {aside.name}")
        leftovers = self._leftover_paths([r for r in scan.records if r.get("type") == "step"])
        for p in leftovers:
            target = p.with_name(p.name + ".set-aside")
            k = 1
            while target.exists():
                target = p.with_name(f"{p.name}.{k}.set-aside")
                k += 1
            os.replace(p, target)
            done.append(f"unfinished file {p.relative_to(self.dir)} moved to {target.name}")
        if done:
            _fsync_dir(self.dir)
        return done

    def read_segment(self, name: str, columns: list[str] | None = None) -> pa.Table:
        """A segment's rows (only plain names that :meth:`check` accepted)."""
        if not _SEGMENT_NAME.match(name):
            raise SessionError(f"segment name {name!r} is not a plain segment name")
        return pq.read_table(self.segments_dir / name, columns=columns)

    def segment_columns(self, name: str) -> list[str]:
        """The columns a segment has (a session recorded before the accelerometer's rows came in
        has no ``accel_g``)."""
        if not _SEGMENT_NAME.match(name):
            raise SessionError(f"segment name {name!r} is not a plain segment name")
        return list(pq.read_schema(self.segments_dir / name).names)


def _check_step_fields(rec: dict[str, Any]) -> str | None:
    seg, ck = rec.get("segment"), rec.get("checkpoint")
    if not isinstance(seg, dict) or not isinstance(seg.get("name"), str) or not _SEGMENT_NAME.match(seg["name"]):
        return "its segment is not a plain segment name inside the session"
    if seg["name"] != f"{rec['step']:06d}.parquet":
        return f"its segment {seg['name']!r} is not the step's own"
    for key in ("rows", "bytes"):
        if not isinstance(seg.get(key), int) or isinstance(seg.get(key), bool) or seg[key] < 0:
            return f"its segment's {key} count is not a whole number"
    if not isinstance(seg.get("sha256"), str) or not re.fullmatch(r"[0-9a-f]{64}", seg["sha256"]):
        return "its segment has no SHA-256"
    if not isinstance(ck, dict) or not isinstance(ck.get("name"), str) or ck["name"] != f"{rec['step']:06d}.json":
        return "its checkpoint is not the step's own plain name"
    if not isinstance(ck.get("sha256"), str) or not re.fullmatch(r"[0-9a-f]{64}", ck["sha256"]):
        return "its checkpoint has no SHA-256"
    for key in ("moves", "dwells"):
        if not isinstance(rec.get(key), list) or not all(isinstance(x, dict) for x in rec[key]):
            return f"its {key} are not a list of records"
    if len(rec["dwells"]) > 1:
        return "it holds more than one dwell"
    if rec.get("estimate") is not None and not isinstance(rec["estimate"], dict):
        return "its estimate is not a record"
    return None
