"""Following a session as it is written: the snapshot the page shows.

:class:`SessionFollower` opens the session through the one session reader at every
:meth:`~SessionFollower.refresh` (the manifest is small; the segments' digests are not
recomputed), reads the rows of the steps it has not seen yet into fixed-size buffers
(:mod:`gyrocompass.core.records.decimation`), and builds one JSON snapshot: what the run is, how far it is, the read-out of
its estimate, the protocol's own figures (from the protocol), the decimated rate with the dwell
means, the temperature, the stage angle commanded and read back, the acquisition's figures and
the latest warning.  A damaged session's snapshot carries the line ``resume`` would print.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from gyrocompass.analysis.scoring import score
from gyrocompass.core.errors import GyrocompassError
from gyrocompass.core.records.samples import CHANNEL_RATE, CHANNEL_TEMPERATURE
from gyrocompass.core.support.jsonable import json_safe
from gyrocompass.sessions import MANIFEST
from gyrocompass.sessions.reader import Session, open_session
from gyrocompass.core.records.decimation import MinMaxSeries, PointSeries

#: The most points of a protocol figure's series sent to the page.
FIGURE_POINTS = 2000
_ROWS = ("time_s", "rate_deg_s", "temperature_c", "phase", "channel", "flags")


def _thin(data: Any, most: int = FIGURE_POINTS) -> Any:
    """A figure's data with every long list thinned to at most ``most`` points (the same stride
    for the lists of one table, the last point kept)."""
    if isinstance(data, dict):
        lengths = {len(v) for v in data.values() if isinstance(v, (list, tuple)) and len(v) > most}
        if len(lengths) == 1:
            n = lengths.pop()
            k = math.ceil(n / most)
            idx = list(range(0, n, k))
            if idx[-1] != n - 1:
                idx.append(n - 1)
            return {key: ([v[i] for i in idx] if isinstance(v, (list, tuple)) and len(v) == n else _thin(v, most))
                    for key, v in data.items()}
        return {key: _thin(v, most) for key, v in data.items()}
    if isinstance(data, tuple):
        return [_thin(v, most) for v in data]
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        return dataclasses.asdict(data)
    return data


class SessionFollower:
    """The snapshot of one session directory, brought up to date by :meth:`refresh`.

    Parameters
    ----------
    directory : path
        The session directory (it may not exist yet: a run about to start).
    rate_buckets : int
        The raw rate's time buckets (about the pixel columns of its plot).
    """

    def __init__(self, directory: str | os.PathLike[str], *, rate_buckets: int = 1200) -> None:
        self.dir = Path(directory)
        self.rate = MinMaxSeries(rate_buckets, first_width_s=0.25)
        self.temperature = MinMaxSeries(600, first_width_s=1.0)
        self.dwells = PointSeries(("t_s", "rate_deg_s", "stage_deg"))
        self.moves = PointSeries(("t_s", "commanded_deg", "read_back_deg"))
        self.flagged = 0
        self.samples = 0
        self.seen_steps = 0
        self.version = 0
        self.finished = False
        self.snapshot: dict[str, Any] = {"version": 0, "state": "waiting", "session": str(self.dir)}
        self._key: tuple[Any, ...] | None = None

    # ------------------------------------------------------------------ reading
    def refresh(self) -> bool:
        """Read what the session added; True when the snapshot changed (its ``version`` then
        counts up)."""
        try:
            session = open_session(self.dir, segments="none")
        except GyrocompassError as exc:
            text = str(exc)
            if not (self.dir / MANIFEST).exists():
                return self._set(("waiting", text), {"state": "waiting", "message": f"waiting for the session: {text}"})
            return self._set(("damage", text), {"state": "damaged", "damage": text})
        except (OSError, ValueError) as exc:
            return self._set(("damage", str(exc)), {"state": "damaged", "damage": f"session {self.dir}: {exc}"})
        for step in session.steps[self.seen_steps:]:
            self._ingest(session, step)
        self.seen_steps = len(session.steps)
        running = session.running_pid is not None
        self.finished = session.end is not None and not running
        key = ("session", len(session.steps), session.end.status_text if session.end else None, running)
        if key == self._key:
            return False
        return self._set(key, self._build(session))

    def _set(self, key: tuple[Any, ...], snapshot: dict[str, Any]) -> bool:
        if key == self._key:
            return False
        self._key = key
        self.version += 1
        self.snapshot = json_safe({"version": self.version, "session": str(self.dir), **snapshot})
        return True

    def _ingest(self, session: Session, step: Any) -> None:
        t0 = float(session.header.get("t0_s", 0.0))
        rows = session.step_rows(step, _ROWS)
        t = rows["time_s"] - t0
        rate = rows["channel"] == CHANNEL_RATE
        good = rate & (rows["flags"] == 0)
        self.samples += int(np.count_nonzero(rate))
        self.flagged += int(np.count_nonzero(rate & (rows["flags"] != 0)))
        self.rate.add(t[good], rows["rate_deg_s"][good])
        temp = rows["channel"] == CHANNEL_TEMPERATURE
        self.temperature.add(t[temp], rows["temperature_c"][temp])
        for d in step.dwells:
            self.dwells.add(0.5 * (d["t_start_s"] + d["t_end_s"]) - t0, d["rate_deg_s"], d["stage_angle_deg"])
        for m in step.moves:
            self.moves.add(float(m["t_end_s"]) - t0, m["commanded_deg"], m["read_back_after_deg"])

    # ------------------------------------------------------------------ the snapshot
    def _build(self, session: Session) -> dict[str, Any]:
        exp = session.experiment
        cfg = exp.config
        q = exp.quantity
        estimates = session.estimates()
        result = score(dict(session.end.result), session.true_heading_deg) if session.end and session.end.result else {}
        elapsed = session.steps[-1].elapsed_s if session.steps else 0.0
        running = session.running_pid is not None
        readout: dict[str, Any] = {"label": q.label if q else "samples recorded", "unit": q.unit if q else ""}
        if q is not None:
            source = result if result.get(q.value_key) is not None else None
            latest = next((e for e in reversed(estimates) if isinstance(e.get(q.value_key), (int, float))), None)
            if source is not None:
                readout.update(value=source[q.value_key], two_sigma=source.get(q.two_sigma_key), final=True)
            elif latest is not None:
                readout.update(value=latest[q.value_key], two_sigma=2 * float(latest.get(q.sd_key, math.nan)), final=False)
        else:
            readout.update(value=self.samples, two_sigma=None, final=bool(result))
        reference = q.reference(result, session.true_heading_deg) if q is not None else None
        figures = [{"kind": f.kind, "caption": f.caption, "data": _thin(f.data)}
                   for f in exp.figures(estimates, result, reference)]
        warning = result.get("warning") or next((e["warning"] for e in reversed(estimates) if e.get("warning")), None)
        if self.flagged:
            note = f"{self.flagged} of {self.samples} samples flagged (saturated or faulty) so far"
            warning = f"{warning}; {note}" if warning else note
        acquisition = dict(session.end.acquisition) if session.end else {}
        acquisition.update(samples=self.samples, flagged=self.flagged,
                           rate_hz=float(cfg.sensor.sample_rate_hz))
        if session.end is None and not running:
            state, message = "interrupted", f"no end record: 'gyrocompass resume {self.dir}' continues it"
        elif running:
            state, message = "running", f"running (process {session.running_pid})"
        else:
            state, message = session.end_status.value if session.end_status else session.status, session.status
            if session.end and session.end.message:
                message = f"{message}: {session.end.message}"
        return {
            "state": state, "message": message, "protocol": exp.name, "sensor": cfg.sensor.name,
            "latitude_deg": cfg.latitude_deg, "duration_s": cfg.duration_s, "elapsed_s": elapsed,
            "remaining_s": max(0.0, cfg.duration_s - elapsed) if running else 0.0, "steps": len(session.steps),
            "simulated": session.true_heading_deg is not None, "readout": readout, "n_estimates": len(estimates),
            "figures": figures, "rate": self.rate.columns(), "temperature": self.temperature.columns(),
            "dwells": self.dwells.columns(), "moves": self.moves.columns(), "acquisition": acquisition,
            "warning": warning, "result": result or None, "complete": session.complete,
        }
