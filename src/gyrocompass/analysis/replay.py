"""Replay: re-run a recorded session's estimation, without hardware.

By default every dwell's means are recomputed from its recorded samples (optionally dropping
more of each dwell's start), with the same function a live dwell uses; then the experiment's
own estimation (:meth:`~gyrocompass.experiments.base.Experiment.consume`) takes them in order.
With the same settings a replay therefore reproduces the live estimate exactly; another
estimator (``batch-gn``, ``sine-fit`` or any registered one) or another sensor model re-estimates
the same measurements.  ``stored_means`` uses the means in the step records instead (fast, no
segment read).
"""

from __future__ import annotations

import math
import os
from typing import Any

from gyrocompass.analysis.scoring import score
from gyrocompass.analysis.sessions import SessionData, SessionSource, open_session, recorded_dwells
from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG, wrap_deg_180
from gyrocompass.core.errors import InputError
from gyrocompass.core.estimation.measurements import DifferencedRate
from gyrocompass.core.estimation.noise_model import paper_ekf_tuning
from gyrocompass.core.estimation.registry import ESTIMATORS, make_estimator
from gyrocompass.core.gyro_model import GyroSpec
from gyrocompass.experiments.registry import experiment_class


def characterize_session(data: SessionData) -> Any:
    """The Allan analysis (a :class:`~gyrocompass.analysis.characterize.Characterization`) of a
    session's dwell samples, with the verdict at its latitude."""
    from gyrocompass.analysis.characterize import characterize_recording
    from gyrocompass.io.recordings import Recording, TimeReport

    config = data.experiment.config
    rate = float(config.sensor.sample_rate_hz)
    rec = Recording(str(data.store.dir), "rate_deg_s", "deg/s", SessionSource(data), rate, TimeReport("session", rate, True))
    return characterize_recording(rec, latitude_deg=config.latitude_deg)


def characterization_summary(res: Any) -> dict[str, Any]:
    """The parts of a characterization a session's result and report carry."""
    d = res.as_dict()
    return {k: d[k] for k in ("noise", "verdict", "taus_s", "oadev", "oadev_ci", "n_samples", "outliers")}


def _sweep_with(data: SessionData, state: Any, estimator: str) -> dict[str, Any]:
    """A sweep's pairs re-estimated by a heading estimator of the registry."""
    cfg = data.experiment.config
    tuning = paper_ekf_tuning(cfg.noise_model, latitude_rad=cfg.latitude_deg * RAD_PER_DEG, dwell_s=cfg.dwell_s,
                              stage_position_sd_deg=cfg.stage_position_sd_deg)
    est = make_estimator(estimator, tuning)
    pairs = state.sweep.pairs
    est.start(0.0, math.pi**2, 0.0)
    for position_deg, t_s, dw, dT in pairs:
        est.update(DifferencedRate(t_s, position_deg * RAD_PER_DEG, dw, dT, 0, 0, 0))
    report = est.estimate()
    if report is None:
        raise InputError(f"session {data.store.dir}: {estimator} finds no heading in the sweep's pairs")
    return {"heading_deg": float(wrap_deg_180(report.heading_rad * DEG_PER_RAD)),
            "heading_two_sigma_deg": 2 * math.sqrt(report.var_rad2) * DEG_PER_RAD, "estimator": estimator}


def replay_session(directory: str | os.PathLike[str], *, estimator: str | None = None, extra_settle_s: float = 0.0,
                   sensor: GyroSpec | None = None, stored_means: bool = False,
                   tilt_compensation: bool | None = None) -> dict[str, Any]:
    """Re-run a session's estimation (see the module notes); returns the result's JSON object.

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
    data = open_session(directory, segments="size" if stored_means else "digest")
    name = data.name
    if name == "characterize":
        if estimator is not None:
            raise InputError(f"--estimator {estimator} does not apply to a characterize session (it has no heading)")
        return {"protocol": name, "complete": data.complete, **characterization_summary(characterize_session(data))}
    if estimator is not None and estimator not in ESTIMATORS:
        raise InputError(f"--estimator {estimator!r} is unknown; use {', '.join(ESTIMATORS)}")
    config = data.experiment.config
    if sensor is not None:
        config = config.replace(sensor=sensor)
    if tilt_compensation is not None:
        config = config.replace(tilt_compensation=tilt_compensation)
    if name == "seek" and estimator is not None:
        config = config.replace(estimator=estimator)
    elif name == "earth-rate" and estimator not in (None, "paper-ekf"):
        raise InputError(f"--estimator {estimator} does not apply to an earth-rate session (it has its own filter)")
    elif name == "sweep" and estimator == "paper-ekf":
        raise InputError("--estimator paper-ekf does not apply to a sweep session: use sine-fit or batch-gn")
    if extra_settle_s > 0 and extra_settle_s >= config.dwell_s:
        raise InputError(f"--settle {extra_settle_s:g} s leaves nothing of the session's {config.dwell_s:g}-s dwells: "
                         "give less than a dwell")
    experiment = experiment_class(name)(config)
    state = experiment.initial_state(float(data.header["t0_s"]))
    n = 0
    try:
        for role, dwell in recorded_dwells(data, skip_s=extra_settle_s, from_samples=not stored_means):
            experiment.take(state, dwell, role)
            n += 1
    except ValueError as exc:
        raise InputError(f"session {data.store.dir}: {exc}") from None
    if n == 0:
        raise InputError(f"session {data.store.dir}: no dwell recorded")
    if data.steps:
        state.now_s = state.t0_s + float(data.steps[-1]["elapsed_s"])
    res = experiment.finish(state)[1]
    if name == "sweep" and estimator not in (None, "sine-fit") and "heading_deg" in res:
        res.update(_sweep_with(data, state, estimator))
    res["complete"] = data.complete
    return score(res, data.truth)
