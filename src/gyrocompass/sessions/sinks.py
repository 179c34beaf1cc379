"""Who receives a run's documents.

Two kinds, as in a run engine of a light source: **critical** sinks (the session store) are
lossless, and their failure stops the run at once; **lossy** sinks (a progress bar, a live view)
only show, and an exception in one never stops a run; it is counted and named in the outcome.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Protocol, runtime_checkable

from gyrocompass.sessions.documents import Document


@runtime_checkable
class Sink(Protocol):
    """Anything that takes documents.

    Attributes
    ----------
    critical : bool
        Whether the run must stop when this sink fails.
    wants_checkpoints : bool
        Whether it needs the states after every step (only a store does; computing them costs).
    """

    critical: bool
    wants_checkpoints: bool

    def __call__(self, doc: Document) -> None:
        """Take one document."""
        ...


def wants_status(sink: Sink) -> bool:
    """Whether a sink shows the progress line (a sink says no with ``wants_status = False``)."""
    return bool(getattr(sink, "wants_status", True))


class NullSink:
    """Drops everything: a run that leaves nothing on disk (Monte-Carlo campaigns)."""

    critical = False
    wants_checkpoints = False
    wants_status = False

    def __call__(self, doc: Document) -> None:
        """Ignore the document."""


class CallbackSink:
    """A lossy sink around a function of one document (a progress display, a live view)."""

    wants_checkpoints = False

    def __init__(self, fn: Callable[[Document], None], *, critical: bool = False) -> None:
        self.fn = fn
        self.critical = critical

    def __call__(self, doc: Document) -> None:
        """Hand the document to the function."""
        self.fn(doc)


class Dispatcher:
    """Hands every document to every sink: critical ones first, their errors propagate; then the
    lossy ones, whose errors are recorded in :attr:`failures` and otherwise ignored."""

    def __init__(self, sinks: Iterable[Sink]) -> None:
        sinks = list(sinks)
        self.critical = [s for s in sinks if s.critical]
        self.lossy = [s for s in sinks if not s.critical]
        self.wants_checkpoints = any(s.wants_checkpoints for s in sinks)
        self.wants_status = any(wants_status(s) for s in sinks)
        self.failures: list[str] = []

    def emit(self, doc: Document) -> None:
        """Deliver one document."""
        for sink in self.critical:
            sink(doc)
        for sink in list(self.lossy):
            try:
                sink(doc)
            except Exception as exc:  # a display that fails must not stop an experiment
                self.failures.append(f"{type(sink).__name__}: {type(exc).__name__}: {exc}")
                self.lossy.remove(sink)
