"""Reading a recorded session back: the one read model of a session, for resume, replay,
report, campaigns and a live view.

:func:`load_session` checks a session completely (the manifest's chain, every segment's and the
last checkpoint's digest, the header) and builds its experiment and its rig's configuration from
the header; :func:`open_session` does the same for a reader, which never takes the session's
lock and never writes: a session whose writer is still at work (its lock is held) reads as
``running``, with whatever is recorded so far.  A :class:`Session` then reads its steps' rows
and dwells.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow.compute as pc

from gyrocompass.core.estimation.measurements import Dwell, dwell_from_rows
from gyrocompass.core.records.samples import CHANNEL_RATE, PHASE_DWELL
from gyrocompass.core.records.sources import SegmentedSource
from gyrocompass.devices.rig_kinds import RigConfig, rig_config_from_dict, rig_true_heading_deg
from gyrocompass.experiments.base import Experiment
from gyrocompass.experiments.registry import make_experiment
from gyrocompass.sessions.documents import EndStatus
from gyrocompass.sessions.store import SessionDamage, SessionStore

#: The columns of a step's rows an estimate is made of.
ROW_COLUMNS = ("time_s", "rate_deg_s", "temperature_c", "phase", "channel", "flags")


@dataclass(frozen=True)
class StepRecord:
    """One step as its (checked) record says.

    Attributes
    ----------
    step : int
        Its index, from 0.
    elapsed_s : float
        Time since the run's start when it ended, s.
    segment : str
        The file of its rows under ``segments/``.
    moves, dwells : list of dict
        Its moves (commanded and read back) and its dwell.
    estimate : dict or None
        What it added to the estimate.
    record : dict
        The record itself (what the store's checkpoint reader takes).
    """

    step: int
    elapsed_s: float
    segment: str
    moves: list[dict[str, Any]]
    dwells: list[dict[str, Any]]
    estimate: dict[str, Any] | None
    record: dict[str, Any]

    @classmethod
    def of(cls, rec: dict[str, Any]) -> StepRecord:
        """The step of a record the store checked."""
        return cls(int(rec["step"]), float(rec["elapsed_s"]), str(rec["segment"]["name"]), list(rec.get("moves") or []),
                   list(rec.get("dwells") or []), rec.get("estimate") or None, rec)


@dataclass(frozen=True)
class EndRecord:
    """How a run ended, as its end record says.

    Attributes
    ----------
    status : EndStatus or None
        The end status (None: one this version does not know).
    status_text : str
        The status as recorded.
    message : str
        Why (the signal, the error).
    result : dict
        The result's JSON object (empty unless completed).
    acquisition : dict
        What the acquisition said of itself (lost frames, CRC errors; real devices).
    """

    status: EndStatus | None
    status_text: str
    message: str
    result: dict[str, Any]
    acquisition: dict[str, Any]

    @classmethod
    def of(cls, rec: dict[str, Any]) -> EndRecord:
        """The end of a record the store checked."""
        text = str(rec.get("status"))
        try:
            status: EndStatus | None = EndStatus(text)
        except ValueError:
            status = None
        result, acq = rec.get("result"), rec.get("acquisition")
        return cls(status, text, str(rec.get("message") or ""), result if isinstance(result, dict) else {},
                   acq if isinstance(acq, dict) else {})


@dataclass
class Session:
    """A checked session: its experiment and rig as recorded, its header, steps and end record.

    Attributes
    ----------
    store : SessionStore
        Its directory's store.
    experiment : Experiment
        The experiment of the header (its configuration as recorded).
    rig_config : RigConfig
        The rig's configuration as recorded.
    header : dict
        The header record.
    steps : list of StepRecord
        The steps, in order.
    end : EndRecord or None
        The last end record, when nothing follows it.
    running_pid : str or None
        The process that holds the session's lock (a writer at work), if any.
    """

    store: SessionStore
    experiment: Experiment[Any, Any]
    rig_config: RigConfig
    header: dict[str, Any]
    steps: list[StepRecord]
    end: EndRecord | None
    running_pid: str | None = None

    @property
    def name(self) -> str:
        """The experiment's name."""
        return self.experiment.name

    @property
    def true_heading_deg(self) -> float | None:
        """The stage zero's true heading, deg, for a simulated rig's session (None: real devices)."""
        return rig_true_heading_deg(self.rig_config)

    @property
    def end_status(self) -> EndStatus | None:
        """How the session ended (None: no end record, or one a newer version wrote)."""
        return None if self.end is None else self.end.status

    @property
    def complete(self) -> bool:
        """Whether the session ended completed."""
        return self.end_status is EndStatus.COMPLETED

    @property
    def status(self) -> str:
        """For people: ``completed``, ``failed``, ``interrupted``, ``running (process N)`` or
        ``no end record``."""
        if self.running_pid is not None:
            return f"running (process {self.running_pid})"
        if self.end is not None:
            return self.end.status_text
        return "no end record (interrupted; resume it)"

    def estimates(self) -> list[dict[str, Any]]:
        """What every step added to the estimate, in order (steps that added nothing left out)."""
        return [s.estimate for s in self.steps if s.estimate]

    def step_rows(self, step: StepRecord, columns: tuple[str, ...] = ROW_COLUMNS) -> dict[str, np.ndarray]:
        """A step's recorded rows as numpy columns."""
        table = self.store.read_segment(step.segment, list(columns))
        return {c: table[c].to_numpy() for c in columns}

    def recorded_dwells(self, *, skip_s: float = 0.0, from_samples: bool = True) -> Iterator[tuple[str, Dwell]]:
        """Every dwell of the session with its role, in order.

        Parameters
        ----------
        skip_s : float
            Leave out this much more of each dwell's start, s (only from the samples).
        from_samples : bool
            Recompute each dwell's means from its recorded rows (the default, the same
            computation a live dwell makes); False takes the means stored in the step records.

        Raises
        ------
        ValueError
            If ``skip_s`` leaves a dwell without a sample.
        """
        for step in self.steps:
            for d in step.dwells:
                role = str(d.get("role", ""))
                stored = Dwell.from_dict(d)
                if not from_samples:
                    yield role, stored
                    continue
                # the accelerometer's means come from its rows, as live (where the segment has them)
                with_accel = "accel_g" in self.store.segment_columns(step.segment)
                rows = self.step_rows(step, ROW_COLUMNS + (("accel_g",) if with_accel else ()))
                yield role, dwell_from_rows(rows, stage_angle_deg=stored.stage_angle_deg, skip_s=skip_s)


def load_session(directory: str | os.PathLike[str], *, segments: str = "digest",
                 allow_torn: bool = False) -> tuple[Session, list[str]]:
    """Check a session completely (reads only) and build its experiment and rig configuration
    from the header; returns it and the check's notes.

    Raises
    ------
    SessionDamage
        For any damage (a torn last line is allowed with ``allow_torn``), a header that cannot be
        used or a last checkpoint the experiment cannot continue from.
    """
    store = SessionStore(directory)
    recs, problems, notes = store.check(segments=segments)
    scan_torn = [p for p in problems if " is torn: " in p]
    if problems and not (allow_torn and problems == scan_torn):
        raise SessionDamage(store.dir, problems)
    header = recs.header
    try:
        experiment = make_experiment(str(header.get("experiment")), header.get("config"))  # type: ignore[arg-type]
        rig_config = rig_config_from_dict(header.get("rig"))  # type: ignore[arg-type]
    except (ValueError, TypeError) as exc:
        raise SessionDamage(store.dir, [f"its header cannot be used: {exc}"]) from None
    if recs.steps:  # the state a resume would continue from must be one this experiment can use
        last = recs.steps[-1]
        try:
            experiment.state_from_dict(store.load_checkpoint(last)["experiment"])
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, SessionDamage):
                raise
            raise SessionDamage(store.dir, [f"checkpoint {last['checkpoint']['name']} cannot be used: {exc}"]) from None
    return (Session(store, experiment, rig_config, header, [StepRecord.of(r) for r in recs.steps],
                    None if recs.end is None else EndRecord.of(recs.end)), notes)


def open_session(directory: str | os.PathLike[str], *, segments: str = "digest") -> Session:
    """A session for a reader (``segments`` as in
    :meth:`~gyrocompass.sessions.store.SessionStore.check`): damage raises
    :class:`~gyrocompass.sessions.store.SessionDamage`; a running session's last line may be
    mid-write and is then left out."""
    pid = SessionStore(directory).running_pid()
    session, _notes = load_session(directory, segments=segments, allow_torn=pid is not None)
    session.running_pid = pid
    return session


class SessionSource(SegmentedSource):
    """The dwell-phase rate samples of a session's segments as one rate source (deg/s)."""

    def __init__(self, session: Session) -> None:
        self.session = session
        counts = []
        for step in session.steps:
            t = session.store.read_segment(step.segment, ["phase", "channel"])
            keep = pc.and_(pc.equal(t["phase"], PHASE_DWELL), pc.equal(t["channel"], CHANNEL_RATE))
            counts.append(int(pc.sum(keep).as_py() or 0))
        super().__init__(counts, self._dwell_rates)

    def _dwell_rates(self, i: int) -> np.ndarray:
        rows = self.session.step_rows(self.session.steps[i], ("rate_deg_s", "phase", "channel"))
        return rows["rate_deg_s"][(rows["phase"] == PHASE_DWELL) & (rows["channel"] == CHANNEL_RATE)]
