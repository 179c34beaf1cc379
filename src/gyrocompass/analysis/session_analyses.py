"""Analyses of a session's recorded samples that an experiment asks for by name
(:attr:`~gyrocompass.experiments.base.Experiment.session_analyses`).

``allan``: the Allan analysis (eq. 1, section 2.1) of every dwell-phase rate sample, with the
noise terms and the verdict at the session's latitude: the result of a ``characterize`` session.
Each analysis gives its summary (plain values: the ``run`` and ``replay`` JSON carry it under its
name), the rows of the report's result table and the report's figure.
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gyrocompass.sessions.reader import Session, SessionSource


@dataclass(frozen=True)
class SessionAnalysis:
    """One analysis of a session's samples.

    Attributes
    ----------
    name : str
        Its key in a result.
    run : callable
        The session to the analysis (an object the other two take).
    summary : callable
        The analysis to plain values.
    figure : callable
        The analysis and the session to ``(png_bytes, caption)``.
    rows : callable
        The summary to the report's ``(label, value, unit)`` rows.
    """

    name: str
    run: Callable[[Session], Any]
    summary: Callable[[Any], dict[str, Any]]
    figure: Callable[[Any, Session], tuple[bytes, str]]
    rows: Callable[[dict[str, Any]], list[tuple[str, str, str]]]


def dwell_recording(data: Session) -> Any:
    """A session's dwell-phase rate samples, in step order, as one recording
    (:class:`~gyrocompass.io.recordings.Recording`, deg/s at the sensor's rate)."""
    from gyrocompass.io.recordings import Recording, TimeReport
    from gyrocompass.io.spill import decoded_once

    rate = float(data.experiment.config.sensor.sample_rate_hz)
    source = decoded_once(SessionSource(data))  # the analysis reads it several times over
    return Recording(str(data.store.dir), "rate_deg_s", "deg/s", source, rate, TimeReport("session", rate, True))


def static_session_recording(directory: str) -> Any:
    """``gyrocompass allan SESSION``: the dwell samples of a session whose dwells all sit at one
    stage angle (a ``characterize`` session: one static record); InputError otherwise, or
    :class:`~gyrocompass.sessions.store.SessionDamage` for a damaged one."""
    from gyrocompass.core.errors import InputError
    from gyrocompass.sessions.reader import open_session

    data = open_session(directory)
    angles = sorted({round(float(d.get("stage_angle_deg", math.nan)) % 360.0, 6) for step in data.steps for d in step.dwells})
    name = type(data.experiment).name
    if not angles:
        raise InputError(f"{directory}: the {name} session has no dwell recorded yet")
    if len(angles) > 1:
        shown = ", ".join(f"{a:g}" for a in angles[:4]) + (", ..." if len(angles) > 4 else "")
        raise InputError(f"{directory}: the {name} session dwelt at {len(angles)} stage angles ({shown} deg): not one "
                         "static record; allan analyses a characterize session (replay and report analyse this one)")
    rec = dwell_recording(data)
    if rec.n_samples == 0:
        raise InputError(f"{directory}: the {name} session's dwells hold no gyro samples")
    return rec


def characterize_session(data: Session) -> Any:
    """The Allan analysis (a :class:`~gyrocompass.analysis.allan_analysis.Characterization`) of a
    session's dwell samples, with the verdict at its latitude."""
    from gyrocompass.analysis.allan_analysis import characterize_recording

    return characterize_recording(dwell_recording(data), latitude_deg=data.experiment.config.latitude_deg)


def characterization_summary(res: Any) -> dict[str, Any]:
    """The parts of a characterization a session's result and report carry."""
    d = res.as_dict()
    return {k: d[k] for k in ("noise", "verdict", "taus_s", "oadev", "oadev_ci", "n_samples", "outliers")}


def _allan_figure(res: Any, data: Session) -> tuple[bytes, str]:
    from gyrocompass.plots.allan_plot import plot_allan

    buf = io.BytesIO()
    plot_allan([res], buf, latitude_deg=data.experiment.config.latitude_deg)
    return buf.getvalue(), "Allan deviation with the observable Earth rate (fig. 1)"


def _allan_rows(allan: dict[str, Any]) -> list[tuple[str, str, str]]:
    from gyrocompass.analysis.allan_analysis import noise_term_rows

    rows = [(label, f"{left} (fit: {right})", "") for label, left, right in noise_term_rows(allan.get("noise") or {})]
    verdict = allan.get("verdict")
    if verdict:
        rows.append(("verdict", f"{verdict.get('status', '').upper()}: {verdict.get('reason', '')}", ""))
    return rows


ANALYSES: dict[str, SessionAnalysis] = {
    "allan": SessionAnalysis("allan", characterize_session, characterization_summary, _allan_figure, _allan_rows),
}


def analyses_of(data: Session) -> list[SessionAnalysis]:
    """The analyses the session's experiment asks for."""
    return [ANALYSES[name] for name in type(data.experiment).session_analyses]


def analysis_summaries(data: Session) -> dict[str, Any]:
    """Each analysis the experiment asks for, run on the session's samples, as its summary under
    its name (what ``run`` and ``replay`` add to a result)."""
    return {a.name: a.summary(a.run(data)) for a in analyses_of(data)}
