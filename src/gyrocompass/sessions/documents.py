"""The documents a run emits, in order: a start (or a resume), one per step done, estimates,
and a stop.

Sinks subscribe to them (:mod:`.sinks`): the session store writes them down losslessly, a
progress display or a live view shows them, a Monte-Carlo run drops them.  Documents are plain
data; a step's rows are numpy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np


class EndStatus(StrEnum):
    """How a run ended, as its end record says (plain strings in the JSON)."""

    COMPLETED = "completed"
    INTERRUPTED = "interrupted"
    FAILED = "failed"
    #: a resume of a session that had completed already: nothing was run
    ALREADY_COMPLETED = "already completed"

    @property
    def finished(self) -> bool:
        """The experiment ran to its end (now or before)."""
        return self in (EndStatus.COMPLETED, EndStatus.ALREADY_COMPLETED)


@dataclass(frozen=True)
class RunStart:
    """A new run: its header (experiment, configuration, rig, versions, command line)."""

    header: dict[str, Any]


@dataclass(frozen=True)
class RunResume:
    """An interrupted run continues at step ``from_step``; ``notes`` say what was set aside."""

    from_step: int
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class StepDone:
    """One experiment step, measured and consumed.

    Attributes
    ----------
    step : int
        Its index, from 0.
    samples : dict of str to ndarray
        Its rows (:data:`~gyrocompass.core.records.samples.STEP_COLUMNS`).
    moves, dwells : list of dict
        Its moves (commanded and read back) and its dwell.
    estimate : dict or None
        What the step added to the estimate.
    checkpoint : dict or None
        The experiment's and the rig's states after the step (present when a sink wants them).
    elapsed_s, duration_s : float
        Time used and time budget, s.
    status : str
        One line for a progress display.
    """

    step: int
    samples: dict[str, np.ndarray]
    moves: list[dict[str, Any]]
    dwells: list[dict[str, Any]]
    estimate: dict[str, Any] | None
    checkpoint: dict[str, Any] | None
    elapsed_s: float
    duration_s: float
    status: str = ""


@dataclass(frozen=True)
class Estimate:
    """An estimate a step added (for live views), after its step is written down."""

    step: int
    elapsed_s: float
    values: dict[str, Any]


@dataclass(frozen=True)
class RunStop:
    """The run ended: ``completed``, ``interrupted`` or ``failed``, with the result if completed."""

    status: str
    message: str
    result: dict[str, Any]
    steps: int
    notes: tuple[str, ...] = field(default=())
    #: a real rig's acquisition figures (rate, jitter, gaps, flagged samples, link errors); empty when simulated
    acquisition: dict[str, Any] = field(default_factory=dict)


Document = RunStart | RunResume | StepDone | Estimate | RunStop
