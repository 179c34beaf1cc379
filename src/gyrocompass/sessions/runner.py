"""The runner: steps an experiment on a rig and hands what happens to its sinks, and always
ends the run with an exit status.

:func:`run_experiment` is the engine: the experiment says what to measure, the runner does the
doing, emits the documents (:mod:`.documents`) to the sinks (:mod:`.sinks`) and in ``finally``
stops the stage, emits the stop document and closes the rig.  SIGTERM, SIGHUP and SIGQUIT end a
run as Ctrl-C does (stage stopped, ``interrupted`` recorded).  :func:`run_session` records a run
into a new session directory; :func:`resume_session` checks an interrupted one completely,
before writing anything, and continues it from its last step.  With a :class:`~.sinks.NullSink`
instead of a session, a run touches no disk (Monte-Carlo campaigns).
"""

from __future__ import annotations

import os
import platform
import signal
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gyrocompass import __version__
from gyrocompass.devices.interfaces import Rig
from gyrocompass.devices.rig_kinds import RigConfig, build_rig
from gyrocompass.experiments.base import Experiment
from gyrocompass.sessions.documents import Document, EndStatus, Estimate, RunResume, RunStart, RunStop, StepDone
from gyrocompass.sessions.reader import Session, load_session
from gyrocompass.sessions.signals import Interrupted, stop_signals_as_interrupts
from gyrocompass.sessions.sinks import Dispatcher, Sink
from gyrocompass.sessions.store import SessionDamage, SessionError, SessionStore

#: How long a resumed real rig may take to home and return, s.
REACQUIRE_TIMEOUT_S = 600.0
@dataclass
class RunOutcome:
    """How a run ended.

    Attributes
    ----------
    status : str
        ``completed``, ``interrupted``, ``failed`` or (a resume of a finished session)
        ``already completed``.
    result : dict
        The experiment's result as plain values (its ``as_dict()``), empty unless completed.
    steps : int
        Steps recorded in all.
    notes : list of str
        What a resume set aside, and any failure of a lossy sink.
    session : Path or None
        The session directory, if the run was recorded.
    typed : object or None
        The experiment's typed result (a ``SeekResult``, ...) when this process computed it.
    """

    status: EndStatus
    result: dict[str, Any]
    steps: int
    notes: list[str] = field(default_factory=list)
    session: Path | None = None
    typed: Any = None

    @property
    def completed(self) -> bool:
        """The experiment ran to its end (in this run or an earlier one)."""
        return EndStatus(self.status).finished


def software_versions() -> dict[str, str]:
    """The versions a session header records."""
    import numpy
    import pyarrow
    import scipy

    return {"gyrocompass": __version__, "python": sys.version.split()[0], "numpy": numpy.__version__,
            "scipy": scipy.__version__, "pyarrow": pyarrow.__version__, "platform": platform.platform()}


def run_experiment(experiment: Experiment[Any, Any], rig: Rig, sinks: Iterable[Sink], *,
                   header: dict[str, Any] | None = None, state: Any = None, first_step: int = 0,
                   resume_notes: tuple[str, ...] = ()) -> RunOutcome:
    """Run ``experiment`` on ``rig`` to its end, emitting its documents to ``sinks``.

    Parameters
    ----------
    experiment, rig
        What to run, and on what.
    sinks : iterable of Sink
        Who receives the documents.
    header : dict, optional
        The start document's header (a new run); the clock at the start is added as ``t0_s``.
    state : optional
        The state to continue from (a resumed run; then ``first_step`` is its next step).
    resume_notes : tuple of str
        What the resume set aside (for the resume document).

    Raises
    ------
    KeyboardInterrupt, Interrupted, Exception
        Whatever stopped the run, after the stage was stopped and the stop document emitted.
    """
    out = Dispatcher(sinks)
    step = first_step
    status, message = EndStatus.FAILED, ""
    result: dict[str, Any] = {}
    typed = None
    # the handlers stand from before the first record to after the end record: a stop signal
    # between them never ends the process with a run begun and no end record
    with stop_signals_as_interrupts() as guard:
        try:
            if state is None:
                state = experiment.initial_state(rig.clock.now_s())
                out.emit(RunStart({**(header or {}), "t0_s": state.t0_s}))
            else:
                out.emit(RunResume(first_step, tuple(resume_notes)))
            while not experiment.done(state):
                guard.check()
                produced = experiment.step(rig, state)
                checkpoint = ({"experiment": experiment.state_to_dict(state), "rig": rig.state_dict()}
                              if out.wants_checkpoints else None)
                elapsed = experiment.elapsed_s(state)
                out.emit(StepDone(step, produced.samples, produced.moves, produced.dwells, produced.estimate, checkpoint,
                                  elapsed, experiment.config.duration_s,
                                  experiment.status(state) if out.wants_status else ""))
                if produced.estimate is not None:
                    out.emit(Estimate(step, elapsed, produced.estimate))
                step += 1
            guard.check()
            finished = experiment.finish(state)
            typed, result = finished.result, finished.as_dict()
            status = EndStatus.COMPLETED
        except Interrupted as exc:
            guard.pending = None
            status, message = EndStatus.INTERRUPTED, f"stopped by {signal.Signals(exc.signum).name}"
            raise
        except KeyboardInterrupt:
            guard.pending = None
            status, message = EndStatus.INTERRUPTED, "interrupted by the user"
            raise
        except Exception as exc:
            status, message = EndStatus.FAILED, f"{type(exc).__name__}: {exc}"
            raise
        finally:
            guard.hold()  # what ends now ends with its end record; a signal now changes nothing
            try:
                rig.stage.stop()
            except Exception:  # a stage that cannot be stopped must not hide why the run ended
                pass
            pending = sys.exc_info()[1]
            try:
                report = getattr(rig, "acquisition", None)
                acquisition = report() if report is not None else {}
            except Exception:
                acquisition = {}
            try:
                out.emit(RunStop(status, message, result, step, tuple(out.failures), acquisition))
            except Exception:
                if pending is None:
                    raise
            finally:
                rig.close()
    return RunOutcome(status, result, step, list(out.failures), typed=typed)


class SessionWriter:
    """The critical sink: writes a run's documents into a session directory (:mod:`.store`)."""

    critical = True
    wants_checkpoints = True
    wants_status = False

    def __init__(self, directory: str | os.PathLike[str], store: SessionStore | None = None) -> None:
        self.directory = Path(directory)
        self.store = store

    def __call__(self, doc: Document) -> None:
        """Write down one document; a failure stops the run."""
        if isinstance(doc, RunStart):
            self.store = SessionStore.create(self.directory, doc.header)
            return
        store = self.store
        if store is None:
            raise SessionError("the session store received a document before the run's start")
        if isinstance(doc, RunResume):
            store.append({"type": "resume", "from_step": doc.from_step, "set_aside": list(doc.notes)})
        elif isinstance(doc, StepDone):
            assert doc.checkpoint is not None
            seg = store.write_segment(doc.step, doc.samples)
            ck = store.write_checkpoint(doc.step, doc.checkpoint)
            store.append({"type": "step", "step": doc.step, "segment": seg, "checkpoint": ck, "moves": doc.moves,
                          "dwells": doc.dwells, "estimate": doc.estimate, "elapsed_s": doc.elapsed_s})
            # the one before stays too: a record torn later still finds its checkpoint
            store.drop_checkpoints_before(doc.step - 1)
        elif isinstance(doc, RunStop):
            try:
                end = {"type": "end", "status": doc.status, "message": doc.message, "result": doc.result,
                       "steps": doc.steps}
                if doc.acquisition:
                    end["acquisition"] = doc.acquisition
                store.append(end)
            finally:
                store.close()


def _header(experiment: Experiment[Any, Any], rig_config: RigConfig, rig: Rig, argv: list[str] | None) -> dict[str, Any]:
    return {"experiment": experiment.name, "config": experiment.config.as_dict(), "rig": rig_config.as_dict(),
            "versions": software_versions(), "argv": list(argv or []), "rig_description": rig.describe()}


def _stop_and_close(rig: Rig) -> None:
    """Tell the stage to stop (it may be homing) and release the rig, whatever fails."""
    try:
        rig.stage.stop()
    except Exception:  # a stage that cannot be stopped must not hide why the start failed
        pass
    rig.close()


def run_session(experiment: Experiment[Any, Any], rig_config: RigConfig, directory: str | os.PathLike[str], *,
                argv: list[str] | None = None, sinks: Iterable[Sink] = (),
                time_scale: float | None = None) -> RunOutcome:
    """Create a session, run the experiment on the rig the configuration describes, to its end
    (a simulated rig paced at ``time_scale`` times real time where given: the session is the
    same, only its wall time changes)."""
    SessionStore.check_new(directory)  # refused before the rig is built or homed
    rig = build_rig(rig_config, time_scale=time_scale)
    try:
        with stop_signals_as_interrupts():  # a stop signal while homing stops the stage, too
            rig.prepare(timeout_s=REACQUIRE_TIMEOUT_S)
    except BaseException:
        _stop_and_close(rig)
        raise
    outcome = run_experiment(experiment, rig, [SessionWriter(directory), *sinks],
                             header=_header(experiment, rig_config, rig, argv))
    outcome.session = Path(directory)
    return outcome


def _check_version(loaded: Session) -> None:
    recorded = (loaded.header.get("versions") or {}).get("gyrocompass")
    if recorded != __version__:
        raise SessionError(f"session {loaded.store.dir} was recorded by gyrocompass {recorded}; this is {__version__}: "
                           f"resume it with gyrocompass {recorded} (replay and report read it as it is)")


def resume_session(directory: str | os.PathLike[str], *, set_aside: bool = False,
                   sinks: Iterable[Sink] = ()) -> RunOutcome:
    """Continue an interrupted session from its last completed step.

    Everything is checked before anything is written: the manifest's chain, every segment's and
    the last checkpoint's digest, the header, the recorded software version, the states.  Crash
    leftovers (unfinished files) are then set aside (kept) and reported; a torn last line only
    with ``set_aside``.

    Raises
    ------
    SessionBusy
        When another process runs or resumes the session.
    SessionDamage, SessionError
        For damage, or a session this version cannot continue; nothing is changed.
    """
    store = SessionStore(directory)
    if not store.dir.is_dir():
        raise SessionError(f"session {store.dir}: no such directory")
    store.acquire_lock()
    try:
        first_scan = store.scan_manifest()
        if not first_scan.records and first_scan.torn_tail:
            if not set_aside:
                raise SessionDamage(store.dir, [f"{first_scan.torn_problem} (the header was never written whole); "
                                                "resume --set-aside moves it aside (kept)"])
            moved = store.set_aside(first_scan, torn=True)
            raise SessionError(f"session {store.dir} held only a torn header ({moved[0]}): nothing was recorded; "
                               "run the experiment again into a new session directory")
        # a finished session: its records say so, and its files must still be the ones recorded
        # (their digests: a flipped byte is damage, as replay and report say, never "completed")
        done, done_problems, _ = store.check(segments="size")
        if not done_problems and done.end is not None and done.end.get("status") == EndStatus.COMPLETED:
            _, digest_problems, _ = store.check(segments="digest")
            if digest_problems:
                raise SessionDamage(store.dir, digest_problems)
            return RunOutcome(EndStatus.ALREADY_COMPLETED, done.end.get("result") or {}, len(done.steps), [], store.dir)
        try:
            loaded, notes = load_session(directory, allow_torn=set_aside)
        except SessionDamage as exc:
            torn = [p for p in exc.problems if " is torn: " in p]
            if torn and len(torn) == len(exc.problems) and not set_aside:
                raise SessionDamage(store.dir, [exc.problems[0] + "; resume --set-aside moves it aside (kept) and "
                                                "continues"]) from None
            raise
        loaded.store = store
        _check_version(loaded)
        if loaded.complete:
            return RunOutcome(EndStatus.ALREADY_COMPLETED, loaded.end.result if loaded.end else {}, len(loaded.steps), [],
                              store.dir)
        experiment = loaded.experiment
        rig = build_rig(loaded.rig_config)
        try:
            with stop_signals_as_interrupts():  # a stop signal while re-homing stops the stage, too
                if loaded.steps:
                    last = loaded.steps[-1]
                    ckpt = store.load_checkpoint(last.record)
                    try:
                        state = experiment.state_from_dict(ckpt["experiment"])
                        rig.load_state_dict(ckpt["rig"])
                    except (KeyError, TypeError, ValueError) as exc:
                        raise SessionDamage(store.dir, [f"checkpoint {last.record['checkpoint']['name']} cannot be used: {exc}"]) from None
                    first = last.step + 1
                    moves = [m for s in loaded.steps for m in s.moves]
                    if moves:
                        rig.reacquire(float(moves[-1]["read_back_after_deg"]), timeout_s=REACQUIRE_TIMEOUT_S)
                else:
                    state = experiment.initial_state(float(loaded.header.get("t0_s", rig.clock.now_s())))
                    first = 0
        except BaseException:
            _stop_and_close(rig)
            raise
        # everything checked: now the writes, under the lock
        scan = store.scan_manifest()
        moved = store.set_aside(scan, torn=set_aside) if (notes or (set_aside and scan.torn_tail)) else []
        store._make_dirs()
        store.mark_lock_holder()
        store._open_for_append(store.scan_manifest())
    except BaseException:
        store.release_lock(refused=True)
        raise
    writer = SessionWriter(store.dir, store)
    outcome = run_experiment(experiment, rig, [writer, *sinks], state=state, first_step=first, resume_notes=tuple(moved))
    outcome.notes = moved + outcome.notes
    outcome.session = store.dir
    return outcome
