"""One simulated run, and many: the library behind ``gyrocompass montecarlo``.

A :class:`RunSpec` is an experiment's configuration, a simulated rig's configuration and the
estimators to score.  :func:`run_one` runs the experiment once with no session on disk, on the
dwell-mean simulator (:mod:`gyrocompass.devices.sim.dwell_means`, the default) or on the full-rate one,
keeping the dwells; every further estimator then takes those very dwells through the
experiment's own estimation, so all of them see the same measurements.  Each estimator's
estimate after every pair (or dwell) is kept with the truth.

:func:`campaign` sends chunks of runs to any ``concurrent.futures``-style executor (a process
pool, or a ``dask.distributed`` client's executor) and hands each finished chunk to a callback as
it arrives; results do not depend on the number of workers or the order in which chunks finish,
because every run's seed comes from ``numpy.random.SeedSequence(root).spawn`` by its index
(:func:`iter_specs`), and it hands the executor a bounded number of chunks at a time, making
the specs as they go out, so that the driver holds neither all specs nor all results.  A chunk
can be a :class:`SpecRange` (:func:`spec_chunks`): a range of run indices whose specs are made
where the chunk runs, so the driver makes none.  The seek with ``best`` runs on the batched engine
of :mod:`~.batched`, the same runs a chunk at a time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent import futures
from concurrent.futures import Executor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from gyrocompass.analysis.scoring import score
from gyrocompass.core.conventions import wrap_deg_180
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.devices.sim.dwell_means import FastSimRig
from gyrocompass.devices.sim.sim_rig import SimRig, SimRigConfig
from gyrocompass.experiments.base import Experiment, ExperimentConfig, Quantity
from gyrocompass.experiments.registry import experiment_class
from gyrocompass.sessions.documents import Document, StepDone
from gyrocompass.sessions.signals import leave_stop_signals_to_parent, stop_signals_deferred


@dataclass(frozen=True)
class RunSpec:
    """One simulated run.

    Attributes
    ----------
    experiment : type
        The experiment's class (carried whole, so a worker needs no registry: a protocol
        registered at run time runs on a cluster too).
    config : ExperimentConfig
        Its configuration (a seek's ``estimator`` runs live and steers when it can).
    rig : SimRigConfig
        The simulated rig (its seed makes the run).
    estimators : tuple of str
        Further estimators to score on the same dwells (where the experiment
        :attr:`~gyrocompass.experiments.base.Experiment.scores_estimators`).
    index : int
        The run's index in its campaign.
    full_rate : bool
        Simulate every sample instead of the dwell means.
    """

    experiment: type[Experiment[Any, Any]]
    config: ExperimentConfig
    rig: SimRigConfig
    estimators: tuple[str, ...] = ()
    index: int = 0
    full_rate: bool = False


@dataclass
class RunResult:
    """What one run gave, by estimator.

    Attributes
    ----------
    index, seed : int
        The run's index and its rig's seed.
    finals : dict of str to dict
        Each estimator's scored result (the JSON of ``run``).
    series : dict of str to list
        Each estimator's estimate after every step that gave one, ``[t_s, estimate, sd,
        reference, error]`` in the unit of the experiment's quantity (seek: the heading against
        the truth, deg; earth-rate: the Earth rate against the theory, deg/s).
    seconds : float
        Wall time of the run, s.
    """

    index: int
    seed: int
    finals: dict[str, dict[str, Any]]
    series: dict[str, list[list[float]]] = field(default_factory=dict)
    seconds: float = 0.0


class _DwellKeeper:
    critical = False
    wants_checkpoints = False
    wants_status = False

    def __init__(self) -> None:
        self._dwells: list[dict[str, Any]] = []
        self.estimates: list[dict[str, Any]] = []

    def __call__(self, doc: Document) -> None:
        if isinstance(doc, StepDone):
            self._dwells += doc.dwells
            if doc.estimate is not None:
                self.estimates.append(doc.estimate)

    @property
    def dwells(self) -> list[tuple[str, Dwell]]:
        """Every dwell with its role (read back only when a further estimator needs them)."""
        return [(str(d.get("role", "")), Dwell.from_dict(d)) for d in self._dwells]


def _against(quantity: Quantity | None, rows: list[list[float]], final: dict[str, Any]) -> list[list[float]]:
    """``[t_s, estimate, sd]`` rows with the reference the final result names and the error."""
    if quantity is None:
        return []
    reference = final.get(quantity.reference_key)
    ref = float(reference) if isinstance(reference, (int, float)) and math.isfinite(reference) else math.nan
    return [[t, v, sd, ref, quantity.error(v, ref)] for t, v, sd in rows]


def run_one(spec: RunSpec) -> RunResult:
    """Run one spec and score every estimator on the same dwells."""
    start = time.perf_counter()
    cls = spec.experiment
    keeper = _DwellKeeper()
    rig = SimRig(spec.rig) if spec.full_rate else FastSimRig(spec.rig)
    live = str(getattr(spec.config, "estimator")) if cls.scores_estimators else cls.name
    names = [live] + [n for n in spec.estimators if n != live]
    experiment = cls.scoring(spec.config, names)
    from gyrocompass.sessions.runner import run_experiment  # (not for the batched engine's campaigns)

    outcome = run_experiment(experiment, rig, [keeper])
    truth = spec.rig.truth
    finals = {live: score(outcome.result, truth.heading_of_zero_deg)}
    series = experiment.campaign_series(keeper.estimates, names)
    dwells = keeper.dwells if len(names) > 1 else []
    for name in names[1:]:
        # the same dwells through the experiment's estimation with this estimator reported
        other = cls.scoring(spec.config.replace(estimator=name), [name])
        state = other.initial_state(0.0)
        added = [other.feed_dwell(state, d, role) for role, d in dwells]
        state.now_s = state.t0_s + float(outcome.result.get("elapsed_s", 0.0))
        finals[name] = score(other.finish(state).as_dict(), truth.heading_of_zero_deg)
        if not series.get(name):
            series[name] = other.campaign_series([a for a in added if a], [name]).get(name, [])
    rows = {n: _against(cls.quantity, r, finals.get(n, {})) for n, r in series.items()}
    return RunResult(spec.index, spec.rig.seed, finals, rows, time.perf_counter() - start)


def warm_kernels() -> None:
    """Load the compiled kernels a run calls (from numba's cache: they are compiled once per
    machine)."""
    from gyrocompass.core.estimation.gls import warm_kernels as warm_estimators
    from gyrocompass.devices.sim.dwell_means import warm_kernels as warm_simulator

    warm_simulator()
    warm_estimators()


def warm_worker(parent_pid: int | None = None) -> None:
    """Start a worker process: its stop signals left to the campaign's driver
    (:func:`~gyrocompass.sessions.signals.leave_stop_signals_to_parent`), one BLAS thread, the
    compiled kernels a run calls loaded (from numba's cache, so the first chunk does not pay for
    it), and, given the pid of the process that started it, end this worker when that process is
    gone (a campaign killed with SIGKILL leaves no worker behind, waiting forever for work).  The
    initializer of the process pool of ``gyrocompass montecarlo``."""
    import os
    import threading

    from threadpoolctl import threadpool_limits

    leave_stop_signals_to_parent()

    # one BLAS thread a worker: the pool has a worker per core, and the small factorisations of
    # a run (the bias-step search) would otherwise spin a second thread against the other worker
    threadpool_limits(1)
    warm_kernels()
    if parent_pid is None:
        return

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="gyrocompass-parent-watch", daemon=True).start()


def run_chunk(specs: Sequence[RunSpec]) -> list[RunResult]:
    """Run a chunk of specs in one task (one worker, one scheduling round trip)."""
    return [run_one(s) for s in specs]


def make_specs(experiment: str, config: ExperimentConfig, rig: SimRigConfig, runs: int, *, root_seed: int = 0,
               estimators: Sequence[str] = (), initial_offset_deg: float | None = 90.0,
               full_rate: bool = False) -> list[RunSpec]:
    """The specs of a campaign (:func:`iter_specs`), as a list."""
    return list(iter_specs(experiment, config, rig, runs, root_seed=root_seed, estimators=estimators,
                           initial_offset_deg=initial_offset_deg, full_rate=full_rate))


def iter_specs(experiment: str, config: ExperimentConfig, rig: SimRigConfig, runs: int, *, root_seed: int = 0,
               estimators: Sequence[str] = (), initial_offset_deg: float | None = 90.0,
               full_rate: bool = False) -> Iterator[RunSpec]:
    """The specs of a campaign, one at a time (a million of them are never all held): run ``i``
    gets its rig seed (and, with ``initial_offset_deg`` None, a uniform true heading) from child
    ``i`` of ``SeedSequence(root_seed)`` (made on its own as ``SeedSequence(root_seed,
    spawn_key=(i,))``, the very child ``spawn`` gives).

    Where the experiment's truth is given from east (the seek), the truth is set from the
    offset: the stage zero lies ``initial_offset_deg`` from east (the paper: 90); other
    experiments keep the rig's truth.  With ``initial_offset_deg`` None, every experiment that
    estimates an angle gets a uniform true heading.
    """
    if runs < 1:
        raise ValueError(f"runs={runs} must be >= 1")
    yield from SpecRange(experiment_class(experiment), config, rig, 0, runs, root_seed, tuple(estimators),
                         initial_offset_deg, full_rate)


@dataclass(frozen=True)
class SpecRange(Sequence[RunSpec]):
    """Runs ``start .. stop - 1`` of a campaign (:func:`iter_specs`), a spec made only when it is
    asked for: a chunk sent to a worker as a few numbers, its specs made there.  The experiment's
    class is carried whole, as in :class:`RunSpec` (a worker needs no registry)."""

    experiment: type[Experiment[Any, Any]]
    config: ExperimentConfig
    rig: SimRigConfig
    start: int
    stop: int
    root_seed: int = 0
    estimators: tuple[str, ...] = ()
    initial_offset_deg: float | None = 90.0
    full_rate: bool = False

    def __len__(self) -> int:
        return self.stop - self.start

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if not -len(self) <= i < len(self):
            raise IndexError(i)
        return self.spec(self.start + (i % len(self)))

    def __iter__(self) -> Iterator[RunSpec]:
        return (self.spec(i) for i in range(self.start, self.stop))

    def seed_and_heading(self, i: int) -> tuple[int, float | None]:
        """Run ``i``'s rig seed and, with a uniform start, its true heading (deg), else None."""
        child = np.random.SeedSequence(self.root_seed, spawn_key=(i,))
        seed_child, heading_child = child.spawn(2)
        seed = int(seed_child.generate_state(1, dtype=np.uint64)[0])
        cls = self.experiment
        if self.initial_offset_deg is None and cls.quantity is not None and cls.quantity.is_angle:
            return seed, float(np.random.default_rng(heading_child).uniform(-180.0, 180.0))
        return seed, None

    def spec(self, i: int) -> RunSpec:
        """Run ``i`` of the campaign."""
        cls = self.experiment
        seed, heading = self.seed_and_heading(i)
        truth = self.rig.truth
        if heading is not None:
            truth = replace(truth, heading_of_zero_deg=heading)
        elif cls.truth_from_east and self.initial_offset_deg is not None:
            truth = replace(truth, heading_of_zero_deg=float(wrap_deg_180(90.0 - self.initial_offset_deg)))
        return RunSpec(cls, self.config, replace(self.rig, seed=seed, truth=truth), self.estimators, i, self.full_rate)


def spec_chunks(experiment: str, config: ExperimentConfig, rig: SimRigConfig, runs: int, chunk_size: int, *,
                root_seed: int = 0, estimators: Sequence[str] = (), initial_offset_deg: float | None = 90.0,
                full_rate: bool = False) -> Iterator[SpecRange]:
    """A campaign's runs (:func:`iter_specs`) in chunks of ``chunk_size``, each a :class:`SpecRange`."""
    if runs < 1:
        raise ValueError(f"runs={runs} must be >= 1")
    cls = experiment_class(experiment)
    for lo in range(0, runs, max(1, int(chunk_size))):
        yield SpecRange(cls, config, rig, lo, min(lo + chunk_size, runs), root_seed, tuple(estimators),
                        initial_offset_deg, full_rate)


def chunked(specs: Iterable[RunSpec], size: int) -> Iterator[list[RunSpec]]:
    """The specs in chunks of ``size`` (the last may be shorter), as they come."""
    chunk: list[RunSpec] = []
    for spec in specs:
        chunk.append(spec)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


#: The longest a stop signal waits to act on while the driver waits for a chunk, seconds.
STOP_CHECK_S = 0.25

#: Chunks sent to the executor ahead of those finished: enough to keep every worker of a large
#: cluster busy, few enough that the driver never holds a campaign's specs.
IN_FLIGHT = 256


def campaign(specs: Iterable[RunSpec] | None, executor: Executor | None = None, *, chunk_size: int = 25,
             on_chunk: Callable[[int, Any], None] | None = None,
             skip: Callable[[int], bool] | None = None, task: Callable[[Any], Any] = run_chunk,
             in_flight: int = IN_FLIGHT, chunks: Iterable[Sequence[RunSpec]] | None = None) -> list[Any]:
    """Every spec's result, in the specs' order; or, with ``on_chunk``, nothing kept.

    Parameters
    ----------
    specs : iterable of RunSpec
        The runs (taken as they are needed: :func:`iter_specs`), in chunks of ``chunk_size``.
    executor : concurrent.futures.Executor, optional
        Where the chunks run (``submit`` returning futures with ``result()``); in this process
        without one.
    chunk_size : int
        Runs per task.
    on_chunk : callable, optional
        Called with a chunk's number and its results as each chunk finishes (to store and reduce
        them); the results are then not kept, so the caller's memory does not grow with the runs.
    skip : callable, optional
        Chunk numbers to leave out (already finished in an earlier, interrupted campaign).
    task : callable
        What runs a chunk (:func:`run_chunk`, or a function that also tabulates its results).
    in_flight : int
        Chunks submitted ahead; the next is submitted as one finishes.
    chunks : iterable of sequences of RunSpec, optional
        The chunks themselves instead of ``specs`` (:func:`spec_chunks`: made where they run).

    Returns
    -------
    list
        Without ``on_chunk``: ``task``'s results of the chunks run, in chunk order (flattened for
        :func:`run_chunk`); with it, an empty list.
    """
    if chunks is None:
        if specs is None:
            raise ValueError("campaign: give specs or chunks")
        chunks = chunked(specs, max(1, int(chunk_size)))
    todo = ((k, chunk) for k, chunk in enumerate(chunks) if skip is None or not skip(k))
    results: dict[int, Any] = {}

    def finished(k: int, result: Any) -> None:
        if on_chunk is not None:
            on_chunk(k, result)
        else:
            results[k] = result

    if executor is None:
        for k, chunk in todo:
            finished(k, task(chunk))
    else:
        pending: dict[futures.Future[Any], int] = {}

        def submit_more() -> None:
            for k, chunk in todo:
                pending[executor.submit(task, chunk)] = k
                if len(pending) >= max(1, in_flight):
                    return

        try:
            submit_more()
            while pending:
                # woken by the first chunk to finish (a process pool's and Dask's executor both give
                # concurrent futures).  A stop signal is held off while the wait takes and gives back
                # the futures' locks: raised in the middle of that, it left one of them held, the
                # pool's thread then waited on it forever to hand over a result, and the campaign
                # never stopped (seen on a loaded machine).  It acts as the wait returns, which it
                # does at least every STOP_CHECK_S.
                with stop_signals_deferred():
                    done, _ = futures.wait(list(pending), timeout=STOP_CHECK_S, return_when=futures.FIRST_COMPLETED)
                for f in sorted(done, key=lambda f: pending[f]):
                    finished(pending.pop(f), f.result())  # and let go of it: a done future keeps its result
                submit_more()
        except BaseException:
            for f in pending:  # a failed chunk or a stop signal: nothing more is started
                f.cancel()
            raise
    if task is run_chunk:
        return [r for k in sorted(results) for r in results[k]]
    return [results[k] for k in sorted(results)]


def finite(x: Any) -> bool:
    """Whether a value is a finite number."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
