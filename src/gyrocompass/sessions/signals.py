"""Stop signals (Ctrl-C, SIGTERM, SIGHUP, SIGQUIT) during a run: the one module that handles them.

Two rules, and the state they need:

- within a run (:func:`stop_signals_as_interrupts`) a stop signal raises an exception in the
  main thread, so the runner stops the stage and writes the end record; Ctrl-C raises
  ``KeyboardInterrupt``, the others :class:`Interrupted`, which says which signal it was;
- while the store writes a record and counts it (:func:`stop_signals_deferred`), a stop signal
  waits until the record is down whole, then acts.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP", "SIGQUIT") if hasattr(signal, n))
#: what a record's write holds back
DEFERRED_SIGNALS = (signal.SIGINT, *STOP_SIGNALS)


class Interrupted(KeyboardInterrupt):
    """A stop signal (SIGTERM, SIGHUP, SIGQUIT) ended the run; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def stop_exception(signum: int) -> KeyboardInterrupt:
    """What a stop signal raises in a run: Ctrl-C a KeyboardInterrupt, the others an
    :class:`Interrupted` that says which they were."""
    return KeyboardInterrupt() if signum == signal.SIGINT else Interrupted(signum)


class _CriticalSections:
    """How deep the main thread is in record writes, and the stop signals that came meanwhile."""

    def __init__(self) -> None:
        self.depth = 0
        self.pending: list[int] = []


_SECTIONS = _CriticalSections()

#: set in a helper process whose parent acts on stop signals (:func:`leave_stop_signals_to_parent`)
_left_to_parent = False


def leave_stop_signals_to_parent() -> None:
    """Make this process a helper whose parent decides when to stop (a campaign's pool worker).

    A terminal's Ctrl-C and Ctrl-\\ (SIGINT, SIGQUIT) reach every process of the foreground group,
    the helpers too: they are ignored here, and the parent, which stops the work, lets what is
    under way end.  SIGTERM and SIGHUP end the process at once, as their default does: a process
    pool ends its workers with SIGTERM once one has died, so a worker must never take it for a
    stop to handle.  And the runs started here raise nothing on a stop signal
    (:func:`stop_signals_as_interrupts` installs no handler): a worker that did, blocked writing
    its result into a full pipe, wrote the raised stop into the same pipe, and the pool waited for
    it for good.  Main thread only (a dask worker runs its tasks on other threads and keeps its
    own signals)."""
    global _left_to_parent
    if threading.current_thread() is not threading.main_thread():
        return
    _left_to_parent = True
    for name, action in (("SIGINT", signal.SIG_IGN), ("SIGQUIT", signal.SIG_IGN),
                         ("SIGTERM", signal.SIG_DFL), ("SIGHUP", signal.SIG_DFL)):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), action)


def in_critical_section() -> bool:
    """Whether the main thread is inside a write whose bookkeeping a stop signal must not cut."""
    return _SECTIONS.depth > 0


def defer_signal(signum: int) -> None:
    """Keep a stop signal for the end of the critical section (a handler's first step)."""
    _SECTIONS.pending.append(signum)


@contextmanager
def stop_signals_deferred() -> Iterator[None]:
    """Hold back stop signals for the block (main thread); they are delivered when it ends.

    Two holds: the main thread's signal mask, and, for a signal the kernel hands to another
    thread (pyarrow's pool, say; Python then runs the handler in the main thread at once), the
    handlers' own check of :func:`in_critical_section`, which keeps the signal here and raises it
    again when the block is done.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, DEFERRED_SIGNALS)
    _SECTIONS.depth += 1
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)  # a blocked signal's handler defers it, too
        _SECTIONS.depth -= 1
        if _SECTIONS.depth == 0 and _SECTIONS.pending:
            signum = _SECTIONS.pending[0]
            _SECTIONS.pending.clear()
            signal.raise_signal(signum)  # now outside: its handler acts


class SignalGuard:
    """What :func:`stop_signals_as_interrupts` yields: :meth:`hold` ends the block's raising."""

    def __init__(self) -> None:
        self.holding = False
        self.pending: int | None = None  # the last stop signal raised, until it ends the run

    def check(self) -> None:
        """Raise the stop signal that came and has not ended the run: a handler's exception raised
        inside a callback from C (numba's, llvmlite's) is printed as "Exception ignored" and lost,
        so the run looks again between its steps."""
        if self.pending is not None and not self.holding:
            signum, self.pending = self.pending, None
            raise stop_exception(signum)

    def hold(self) -> None:
        """From now on a stop signal is ignored instead of raised: the run is ending anyway, and
        its end record must be written whole."""
        self.holding = True


@contextmanager
def stop_signals_as_interrupts() -> Iterator[SignalGuard]:
    """Within the block, a stop signal raises :class:`Interrupted` (main thread only), until the
    guard it yields is told to :meth:`~SignalGuard.hold`."""
    guard = SignalGuard()
    if threading.current_thread() is not threading.main_thread() or _left_to_parent:
        yield guard
        return

    def handler(signum: int, frame: object) -> None:
        if guard.holding:
            return
        if in_critical_section():  # a record is being written and counted
            defer_signal(signum)
            return
        # kept too, in case the exception is swallowed where it lands (SignalGuard.check)
        guard.pending = signum
        raise stop_exception(signum)

    # SIGINT too where the process was started with it ignored (a background job of a script, a
    # test runner's worker): a run must always stop on Ctrl-C
    old = {s: signal.signal(s, handler) for s in (*STOP_SIGNALS, signal.SIGINT)}
    try:
        yield guard
    finally:
        for s, h in old.items():
            signal.signal(s, h)
