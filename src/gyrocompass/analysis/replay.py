"""Replay: re-run a recorded session's estimation, without hardware.

By default every dwell's means are recomputed from its recorded samples (optionally dropping
more of each dwell's start), with the same function a live dwell uses; then the experiment's
own estimation (:meth:`~gyrocompass.experiments.base.Experiment.consume`) takes them in order.
With the same settings a replay therefore reproduces the live estimate exactly; another
estimator (``batch-gn``, ``sine-fit`` or any registered one) or another sensor model re-estimates
the same measurements.  ``stored_means`` uses the means in the step records instead (fast, no
segment read).  What applies (an estimator, the analyses of the samples) the session's
experiment says (:meth:`~gyrocompass.experiments.base.Experiment.replay_config`).
"""

from __future__ import annotations

import os
from typing import Any

from gyrocompass.analysis.scoring import score
from gyrocompass.analysis.session_analyses import analysis_summaries
from gyrocompass.core.errors import InputError
from gyrocompass.core.estimation.estimator_registry import ESTIMATORS
from gyrocompass.core.physics.gyro_model import GyroSpec
from gyrocompass.sessions.reader import open_session


def replay_session(directory: str | os.PathLike[str], *, estimator: str | None = None, extra_settle_s: float = 0.0,
                   sensor: GyroSpec | None = None, stored_means: bool = False,
                   tilt_compensation: bool | None = None, analyses: bool = True) -> dict[str, Any]:
    """Re-run a session's estimation (see the module notes); returns the result's JSON object,
    with the summary of every analysis of the samples the experiment asks for (``analyses``).

    Raises
    ------
    InputError
        For an estimator that does not apply to the experiment, an extra settling that leaves a
        dwell empty, or a session without a dwell.
    SessionDamage
        For a damaged session (nothing is read from it then).
    """
    if stored_means and extra_settle_s > 0:
        raise InputError("--settle needs the samples: it cannot be combined with --stored-means")
    if estimator is not None and estimator not in ESTIMATORS:
        raise InputError(f"--estimator {estimator!r} is unknown; use {', '.join(ESTIMATORS)}")
    data = open_session(directory, segments="size" if stored_means else "digest")
    kind = type(data.experiment)
    config = data.experiment.config
    if sensor is not None:
        config = config.replace(sensor=sensor)
    if tilt_compensation is not None:
        config = config.replace(tilt_compensation=tilt_compensation)
    try:
        config = kind.replay_config(config, estimator)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if extra_settle_s > 0 and extra_settle_s >= config.dwell_s:
        raise InputError(f"--settle {extra_settle_s:g} s leaves nothing of the session's {config.dwell_s:g}-s dwells: "
                         "give less than a dwell")
    experiment = kind(config)
    state = experiment.initial_state(float(data.header["t0_s"]))
    n = 0
    try:
        for role, dwell in data.recorded_dwells(skip_s=extra_settle_s, from_samples=not stored_means):
            experiment.feed_dwell(state, dwell, role)
            n += 1
    except ValueError as exc:
        raise InputError(f"session {data.store.dir}: {exc}") from None
    if n == 0:
        raise InputError(f"session {data.store.dir}: no dwell recorded")
    if data.steps:
        state.now_s = state.t0_s + data.steps[-1].elapsed_s
    try:
        res = experiment.replay_result(state, experiment.finish(state).as_dict(), estimator)
    except ValueError as exc:
        raise InputError(f"session {data.store.dir}: {exc}") from None
    res["complete"] = data.complete
    if analyses:
        res.update(analysis_summaries(data))
    return score(res, data.true_heading_deg)
