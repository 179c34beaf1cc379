"""One simulated run, and many: the library behind campaigns.

A :class:`RunSpec` is an experiment's configuration, a simulated rig's configuration and the
estimators to score.  :func:`run_one` runs the experiment once on the simulated rig with no
session (a :class:`~gyrocompass.sessions.sinks.NullSink` plus a sink that keeps the dwells),
then replays those very dwells through every further estimator, so all of them see the same
measurements; each result is scored against the rig's truth.  :func:`campaign` maps
:func:`run_one` over specs with any ``concurrent.futures``-style executor.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

from gyrocompass.analysis.scoring import score
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.devices.sim.rig import SimRig, SimRigConfig
from gyrocompass.experiments.base import ExperimentConfig
from gyrocompass.experiments.registry import experiment_class
from gyrocompass.sessions.documents import Document, StepDone
from gyrocompass.sessions.runner import run_experiment


@dataclass(frozen=True)
class RunSpec:
    """One simulated run.

    Attributes
    ----------
    experiment : str
        The experiment's name.
    config : ExperimentConfig
        Its configuration (its ``estimator`` runs live for a seek).
    rig : SimRigConfig
        The simulated rig (its seed makes the run).
    estimators : tuple of str
        Further estimators to score on the same dwells (seek only).
    """

    experiment: str
    config: ExperimentConfig
    rig: SimRigConfig
    estimators: tuple[str, ...] = field(default=())


class _DwellKeeper:
    critical = False
    wants_checkpoints = False
    wants_status = False

    def __init__(self) -> None:
        self.dwells: list[tuple[str, Dwell]] = []

    def __call__(self, doc: Document) -> None:
        if isinstance(doc, StepDone):
            self.dwells += [(str(d.get("role", "")), Dwell.from_dict(d)) for d in doc.dwells]


def run_one(spec: RunSpec) -> dict[str, dict[str, Any]]:
    """The scored results of one run, by estimator name (the live one first)."""
    cls = experiment_class(spec.experiment)
    keeper = _DwellKeeper()
    outcome = run_experiment(cls(spec.config), SimRig(spec.rig), [keeper])
    live = getattr(spec.config, "estimator", spec.experiment)
    out = {live: score(outcome.result, spec.rig.truth)}
    for name in spec.estimators:
        if name == live:
            continue
        other = cls(spec.config.replace(estimator=name))
        state = other.initial_state(0.0)
        for role, d in keeper.dwells:
            other.take(state, d, role)
        state.now_s = state.t0_s + outcome.result.get("elapsed_s", 0.0)
        out[name] = score(other.finish(state)[1], spec.rig.truth)
    return out


def campaign(specs: Iterable[RunSpec], executor: Executor | None = None,
             fn: Callable[[RunSpec], Any] = run_one) -> Sequence[Any]:
    """``fn`` of every spec, in the specs' order, on ``executor`` (in this process without one)."""
    specs = list(specs)
    if executor is None:
        return [fn(s) for s in specs]
    return list(executor.map(fn, specs))
