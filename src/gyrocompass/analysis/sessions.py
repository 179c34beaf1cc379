"""Reading a recorded session back: its checked records, its status, its dwells and raw rows.

Readers never take the session's lock and never write.  A session whose writer is still at work
(its lock is held) reads as ``running``, with whatever is recorded so far.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow.compute as pc

from gyrocompass.core.estimation.measurements import Dwell, dwell_from_rows
from gyrocompass.core.samples import CHANNEL_RATE, PHASE_DWELL
from gyrocompass.core.sources import SegmentedSource
from gyrocompass.devices.rigs import rig_true_heading_deg
from gyrocompass.experiments.base import Experiment
from gyrocompass.sessions.documents import EndStatus
from gyrocompass.sessions.runner import LoadedSession, load_session
from gyrocompass.sessions.store import SessionStore

ROW_COLUMNS = ("time_s", "rate_deg_s", "temperature_c", "phase", "channel", "flags")


@dataclass
class SessionData:
    """A checked session: its header, steps, end record and whether a writer holds it now."""

    loaded: LoadedSession
    running_pid: str | None

    @property
    def store(self) -> SessionStore:
        """The session's store."""
        return self.loaded.store

    @property
    def header(self) -> dict[str, Any]:
        """The header record."""
        return self.loaded.header

    @property
    def steps(self) -> list[dict[str, Any]]:
        """The step records, in order."""
        return self.loaded.steps

    @property
    def end(self) -> dict[str, Any] | None:
        """The last end record, when nothing follows it."""
        return self.loaded.end

    @property
    def experiment(self) -> Experiment[Any, Any]:
        """The experiment of the header (its configuration as recorded)."""
        return self.loaded.experiment

    @property
    def name(self) -> str:
        """The experiment's name."""
        return self.loaded.experiment.name

    @property
    def true_heading_deg(self) -> float | None:
        """The stage zero's true heading, deg, for a simulated rig's session (None: real devices)."""
        return rig_true_heading_deg(self.loaded.rig_config)

    @property
    def complete(self) -> bool:
        """Whether the session ended completed."""
        return bool(self.end and self.end.get("status") == EndStatus.COMPLETED)

    @property
    def status(self) -> str:
        """``completed``, ``failed``, ``interrupted``, ``running (process N)`` or ``no end record``."""
        if self.running_pid is not None:
            return f"running (process {self.running_pid})"
        if self.end is not None:
            return str(self.end.get("status"))
        return "no end record (interrupted; resume it)"

    def estimates(self) -> list[dict[str, Any]]:
        """What every step added to the estimate, in order (steps that added nothing left out)."""
        return [s["estimate"] for s in self.steps if s.get("estimate")]


def open_session(directory: str | os.PathLike[str], *, segments: str = "digest") -> SessionData:
    """Check a session (reads only; ``segments`` as in
    :meth:`~gyrocompass.sessions.store.SessionStore.check`) and return it; damage raises
    :class:`~gyrocompass.sessions.store.SessionDamage` (a running session's last line may be
    mid-write and is then left out)."""
    pid = SessionStore(directory).running_pid()
    loaded, _notes = load_session(directory, segments=segments, allow_torn=pid is not None)
    return SessionData(loaded, pid)


def step_rows(data: SessionData, step: dict[str, Any], columns: tuple[str, ...] = ROW_COLUMNS) -> dict[str, np.ndarray]:
    """A step's recorded rows as numpy columns."""
    table = data.store.read_segment(step["segment"]["name"], list(columns))
    return {c: table[c].to_numpy() for c in columns}


def recorded_dwells(data: SessionData, *, skip_s: float = 0.0, from_samples: bool = True) -> Iterator[tuple[str, Dwell]]:
    """Every dwell of the session with its role, in order.

    Parameters
    ----------
    skip_s : float
        Leave out this much more of each dwell's start, s (only from the samples).
    from_samples : bool
        Recompute each dwell's means from its recorded rows (the default, the same computation a
        live dwell makes); False takes the means stored in the step records (fast).

    Raises
    ------
    ValueError
        If ``skip_s`` leaves a dwell without a sample.
    """
    for step in data.steps:
        for d in step["dwells"]:
            role = str(d.get("role", ""))
            stored = Dwell.from_dict(d)
            if not from_samples:
                yield role, stored
                continue
            # the accelerometer's means come from its rows, as live (where the segment has them)
            with_accel = "accel_g" in data.store.segment_columns(step["segment"]["name"])
            rows = step_rows(data, step, ROW_COLUMNS + (("accel_g",) if with_accel else ()))
            yield role, dwell_from_rows(rows, stage_angle_deg=stored.stage_angle_deg, skip_s=skip_s)


class SessionSource(SegmentedSource):
    """The dwell-phase rate samples of a session's segments as one rate source (deg/s)."""

    def __init__(self, data: SessionData) -> None:
        self.data = data
        counts = []
        for step in data.steps:
            t = data.store.read_segment(step["segment"]["name"], ["phase", "channel"])
            keep = pc.and_(pc.equal(t["phase"], PHASE_DWELL), pc.equal(t["channel"], CHANNEL_RATE))
            counts.append(int(pc.sum(keep).as_py() or 0))
        super().__init__(counts, self._dwell_rates)

    def _dwell_rates(self, i: int) -> np.ndarray:
        rows = step_rows(self.data, self.data.steps[i], ("rate_deg_s", "phase", "channel"))
        return rows["rate_deg_s"][(rows["phase"] == PHASE_DWELL) & (rows["channel"] == CHANNEL_RATE)]
