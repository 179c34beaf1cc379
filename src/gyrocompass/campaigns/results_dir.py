"""A campaign's directory: what it is, and its results, chunk by chunk, as Parquet.

::

    campaign.json                 the campaign's definition (a killed campaign resumes only the same one)
    steps/chunk-NNNNNN.parquet    a row per run, estimator and pair (or dwell): time, estimate,
                                  reported sd, truth, error
    finals/chunk-NNNNNN.parquet   a row per run and estimator: the final result

Each chunk's two files are written to temporary names and renamed into place when the chunk has
finished, so a campaign killed at any moment keeps every finished run once, and a resumed one
runs only the chunks that have no files.
"""

from __future__ import annotations

import json
import os
import time
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from gyrocompass.campaigns.runs import RunResult
from gyrocompass.campaigns.summary import CampaignSummary
from gyrocompass.core.errors import InputError
from gyrocompass.io.input_files import check_small_file

DEFINITION = "campaign.json"
_CHUNK = re.compile(r"^chunk-([0-9]{6})\.parquet$")


class CampaignDir:
    """One campaign's output directory."""

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.dir = Path(directory)
        self.definition: dict[str, Any] | None = None

    def open(self, definition: dict[str, Any]) -> None:
        """Start or continue the campaign ``definition`` here.

        Raises
        ------
        InputError
            If the directory holds another campaign, or other files.
        """
        path = self.dir / DEFINITION
        if path.exists():
            check_small_file(path, f"--out {self.dir}: {DEFINITION}")  # (a pipe would be read for ever)
            try:
                held = json.loads(path.read_text(encoding="utf-8"))
            except (ValueError, UnicodeDecodeError):
                raise InputError(f"--out {self.dir}: {DEFINITION} is not a campaign's definition") from None
            if held != json.loads(json.dumps(definition)):
                diff = sorted(k for k in set(held) | set(definition) if held.get(k) != definition.get(k))
                raise InputError(f"--out {self.dir} holds another campaign (it differs in {', '.join(diff)}); "
                                 "choose another directory")
            self.definition = held
            return
        if self.dir.exists() and (not self.dir.is_dir() or any(self.dir.iterdir())):
            raise InputError(f"--out {self.dir} exists and is not a campaign's directory; choose another")
        self.dir.mkdir(parents=True, exist_ok=True)
        for sub in ("steps", "finals"):
            (self.dir / sub).mkdir(exist_ok=True)
        tmp = path.with_name(path.name + ".partial")
        tmp.write_text(json.dumps(definition, indent=1), encoding="utf-8")
        os.replace(tmp, path)
        self.definition = json.loads(json.dumps(definition))

    def finished_chunks(self) -> set[int]:
        """The chunks whose results are all down."""
        have = [{int(m.group(1)) for p in (self.dir / sub).glob("chunk-*.parquet") if (m := _CHUNK.match(p.name))}
                for sub in ("steps", "finals")]
        return have[0] & have[1]

    def expected_runs(self, k: int) -> set[int] | None:
        """The run indices chunk ``k`` must hold, from the definition (None without one)."""
        d = self.definition
        if not d or "runs" not in d or "chunk" not in d:
            return None
        size, runs = int(d["chunk"]), int(d["runs"])
        return set(range(k * size, min((k + 1) * size, runs)))

    def check_chunks(self) -> list[str]:
        """Set aside every finished chunk whose files cannot be read or hold other runs than the
        chunk's (a truncated write, a file copied over another), so that the campaign computes it
        again; returns what was set aside, one line each (the files are kept, renamed
        ``*.damaged``)."""
        notes = []
        for k in sorted(self.finished_chunks()):
            paths = [self.dir / sub / f"chunk-{k:06d}.parquet" for sub in ("steps", "finals")]
            why = None
            try:
                runs = [set(pq.read_table(p, columns=["run"]).column("run").to_pylist()) for p in paths]
                want = self.expected_runs(k)
                if want is not None and runs[1] != want:
                    why = (f"holds runs {min(runs[1], default=-1)}..{max(runs[1], default=-1)}, not "
                           f"{min(want)}..{max(want)}")
                elif not runs[0] <= runs[1]:
                    why = "its steps and finals hold different runs"
            except (pa.ArrowException, OSError, KeyError) as exc:
                why = f"cannot be read ({str(exc).splitlines()[0][:80]})"
            if why is not None:
                for p in paths:
                    if p.exists():
                        os.replace(p, p.with_name(p.name + ".damaged"))
                notes.append(f"chunk {k} {why}: set aside (*.damaged) and computed again")
        return notes

    def write_chunk(self, k: int, tables: tuple[pa.Table, pa.Table]) -> None:
        """Write one finished chunk's tables (:func:`chunk_tables`): steps first, finals last, so a
        chunk counts once both are there."""
        for sub, table in zip(("steps", "finals"), tables):
            path = self.dir / sub / f"chunk-{k:06d}.parquet"
            tmp = path.with_name(path.name + ".partial")
            # a dictionary for the columns of few values only (every float differs: 5.7 -> 2.6 ms a
            # 250-run chunk's steps, 16 % smaller)
            pq.write_table(table, tmp, compression="zstd", use_dictionary=[c for c in ("estimator", "step")
                                                                           if c in table.column_names])
            os.replace(tmp, path)

    def read_chunk(self, k: int) -> tuple[pa.Table, pa.Table]:
        """One finished chunk's steps and finals.

        Raises
        ------
        InputError
            When it cannot be read (damaged after :meth:`check_chunks`).
        """
        try:
            return (pq.read_table(self.dir / "steps" / f"chunk-{k:06d}.parquet"),
                    pq.read_table(self.dir / "finals" / f"chunk-{k:06d}.parquet"))
        except (pa.ArrowException, OSError) as exc:
            raise InputError(f"--out {self.dir}: a results chunk cannot be read ({str(exc).splitlines()[0][:80]}); "
                             "run the same command again to compute it anew") from None

    def merge_in_order(self, acc: CampaignSummary, total: int) -> Callable[[int, CampaignSummary | None], None]:
        """A function taking each chunk's summary as it finishes (in any order) that adds them to
        ``acc`` in chunk order, reading the chunks finished before (an interrupted campaign's)
        from here as their turn comes; call it with ``(-1, None)`` at the end.  Float sums then
        add up in one order whatever the executor (a process pool, Dask) and after a resume: the
        summary is the same to the bit."""
        pending: dict[int, CampaignSummary] = {}
        before = self.finished_chunks()
        nxt = [0]

        def add(k: int, summary: CampaignSummary | None) -> None:
            if summary is not None:
                pending[k] = summary
            while nxt[0] < total:
                k = nxt[0]
                if k in pending:
                    acc.merge(pending.pop(k))
                elif k in before:
                    acc.merge(self.chunk_summary(k, acc))
                else:
                    break
                nxt[0] += 1

        return add

    def chunk_summary(self, k: int, like: CampaignSummary) -> CampaignSummary:
        """Finished chunk ``k`` summarised on its own, as where it ran (:func:`run_chunk_tables`),
        for a summary like ``like``: merged, it adds the same sums."""
        one = CampaignSummary(like.experiment, like.quantity)
        one.add_tables(*self.read_chunk(k))
        return one

    def summarize_into(self, acc: CampaignSummary, chunks) -> None:
        """Add these finished chunks to a summary, in order, one chunk in memory at a time."""
        for k in sorted(chunks):
            acc.merge(self.chunk_summary(k, acc))

    def read(self) -> tuple[pa.Table, pa.Table]:
        """Every finished chunk's steps and finals.

        Raises
        ------
        InputError
            A chunk that cannot be read (damaged after :meth:`check_chunks`).
        """
        chunks = sorted(self.finished_chunks())
        try:
            steps = [pq.read_table(self.dir / "steps" / f"chunk-{k:06d}.parquet") for k in chunks]
            finals = [pq.read_table(self.dir / "finals" / f"chunk-{k:06d}.parquet") for k in chunks]
        except (pa.ArrowException, OSError) as exc:
            raise InputError(f"--out {self.dir}: a results chunk cannot be read ({str(exc).splitlines()[0][:80]}); "
                             "run the same command again to compute it anew") from None
        return pa.concat_tables(steps), pa.concat_tables(finals)


def chunk_tables(results: list[RunResult]) -> tuple[pa.Table, pa.Table]:
    """A chunk's results as its two tables (built where the chunk ran, so the driver only writes)."""
    steps: dict[str, list[Any]] = {c: [] for c in ("run", "seed", "estimator", "step", "t_s", "estimate",
                                                    "sd", "truth", "error")}
    finals: dict[str, list[Any]] = {c: [] for c in ("run", "seed", "estimator", "json")}
    for r in results:
        for name, rows in r.series.items():
            for i, (t, est, sd, truth, err) in enumerate(rows):
                for c, v in zip(steps, (r.index, r.seed, name, i, t, est, sd, truth, err)):
                    steps[c].append(v)
        for name, final in r.finals.items():
            for c, v in zip(finals, (r.index, r.seed, name, json.dumps(final, allow_nan=True))):
                finals[c].append(v)
    built = [pa.table({c: pa.array(v, type=pa.uint64() if c == "seed" else None) for c, v in cols.items()})
             for cols in (steps, finals)]
    return built[0], built[1]


@dataclass
class ChunkResult:
    """What a chunk sends back from where it ran: its two tables, to be written, and its summary,
    reduced there (:class:`~.summary.CampaignSummary`), to be added up."""

    steps: pa.Table
    finals: pa.Table
    summary: CampaignSummary
    runs: int
    seconds: float = 0.0  # the chunk's own time where it ran


def run_chunk_tables(specs: list) -> ChunkResult:
    """Run a chunk (:func:`~gyrocompass.campaigns.runs.run_chunk`): its tables and its summary."""
    from gyrocompass.campaigns.runs import run_chunk

    start = time.perf_counter()
    results = run_chunk(specs)
    kind = specs[0].experiment
    steps, finals = chunk_tables(results)
    acc = CampaignSummary(kind.name, kind.quantity)
    acc.add_tables(steps, finals)  # as a resumed campaign reads the chunk back: the same sums
    return ChunkResult(steps, finals, acc, len(results), time.perf_counter() - start)
