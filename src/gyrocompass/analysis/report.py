"""``gyrocompass report``: one self-contained HTML file with the figures embedded, and a JSON
summary beside it.

The report reads the session and writes only its two outputs: never into a session directory,
never over a file it did not write itself (its HTML carries a generator mark), and the summary
never over the HTML.
"""

from __future__ import annotations

import base64
import html
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from gyrocompass.analysis.replay import characterization_summary, characterize_session, replay_session
from gyrocompass.analysis.scoring import score
from gyrocompass.analysis.sessions import SessionData, open_session, step_rows
from gyrocompass.core.errors import InputError
from gyrocompass.core.samples import CHANNEL_RATE
from gyrocompass.plots import session_plots

GENERATOR = "gyrocompass report"


def _img(png: bytes, alt: str) -> str:
    return (f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}"/>'
            f"<figcaption>{html.escape(alt)}</figcaption></figure>")


def _environment(data: SessionData, max_points: int = 20000):
    ts, temps, angles = [], [], []
    for step in data.steps:
        rows = step_rows(data, step, ("time_s", "temperature_c", "stage_angle_deg", "channel"))
        keep = rows["channel"] == CHANNEL_RATE
        k = max(1, int(np.count_nonzero(keep)) // 200)
        ts.append(rows["time_s"][keep][::k])
        temps.append(rows["temperature_c"][keep][::k])
        angles.append(rows["stage_angle_deg"][keep][::k])
    if not ts or not sum(t.size for t in ts):
        return None
    t, T, A = np.concatenate(ts), np.concatenate(temps), np.concatenate(angles)
    k = max(1, t.size // max_points)
    return t[::k] - t[0], T[::k], A[::k]


def _check_outputs(session_dir: Path, out: Path) -> Path:
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"--out {out}: the report is HTML; give a .html name (its JSON summary goes beside it)")
    summary = out.with_suffix(".json")
    resolved = out.resolve()
    session = session_dir.resolve()
    if resolved.parent == session or session in resolved.parents:
        raise InputError(f"--out {out}: a report is never written into the session directory it reads")
    if out.exists() and (out.is_dir() or GENERATOR not in out.read_text(encoding="utf-8", errors="replace")[:2000]):
        raise InputError(f"--out {out} exists and is not a gyrocompass report; remove it or choose another name")
    if summary.exists():
        try:
            ours = summary.is_file() and {"session", "protocol"} <= set(json.loads(summary.read_text(encoding="utf-8")))
        except (ValueError, UnicodeDecodeError, TypeError):
            ours = False
        if not ours:
            raise InputError(f"--out {out}: its summary {summary} exists and is not a gyrocompass report's; "
                             "remove it or choose another name")
    return summary


def write_report(directory: str | os.PathLike[str], out_path: str | os.PathLike[str]) -> Path:
    """Write the report; returns the path of the JSON summary.

    Raises
    ------
    InputError
        For an output that is not ``.html``, lies in the session directory, or would overwrite a
        file the report did not write.
    """
    out = Path(out_path)
    summary_path = _check_outputs(Path(directory), out)
    data = open_session(directory)
    cfg = data.experiment.config
    summary: dict[str, Any] = {
        "session": str(data.store.dir), "protocol": data.name, "status": data.status, "steps": len(data.steps),
        "sensor": cfg.sensor.name, "latitude_deg": cfg.latitude_deg,
        "config": {k: v for k, v in cfg.as_dict().items() if k != "sensor"},
    }
    if data.end and data.end.get("result"):
        summary["result"] = score(data.end["result"], data.truth)
    if data.end and data.end.get("acquisition"):
        summary["acquisition"] = data.end["acquisition"]
    rig = data.header.get("rig_description", {})
    if rig.get("kind") == "hardware":
        summary["rig"] = rig
    figures = []
    truth = data.truth
    est = data.estimates()
    if data.name == "seek" and any("heading_deg" in e for e in est):
        h = [e for e in est if "heading_deg" in e]
        figures.append(_img(session_plots.heading_figure(
            [x["t_s"] for x in h], [x["heading_deg"] for x in h], [x["heading_sd_deg"] for x in h],
            truth.heading_of_zero_deg if truth else None), "Heading of the stage zero with 2-sigma bounds (fig. 7)"))
    elif data.name == "earth-rate" and est:
        from gyrocompass.core.earth import horizontal_earth_rate_deg_s

        theo = horizontal_earth_rate_deg_s(cfg.latitude_deg)
        figures.append(_img(session_plots.earth_rate_figure(
            [e["t_s"] for e in est], [e["earth_rate_deg_s"] for e in est], [e["earth_rate_sd_deg_s"] for e in est], theo),
            "Observable Earth rate with 2-sigma and the theoretical value (fig. 5)"))
    elif data.name == "sweep" and est:
        res = replay_session(directory)
        summary["replay"] = res
        if "heading_deg" in res:
            figures.append(_img(session_plots.sweep_figure(
                [e["position_deg"] for e in est], [e["delta_omega_deg_s"] for e in est], res["heading_deg"],
                res["earth_rate_deg_s"]), "Differenced rates against stage angle with the fitted sine (fig. 6)"))
    elif data.name == "characterize" and data.steps:
        from gyrocompass.plots.allan_plot import plot_allan

        res = characterize_session(data)
        summary["allan"] = characterization_summary(res)
        buf = io.BytesIO()
        plot_allan([res], buf, latitude_deg=cfg.latitude_deg)
        figures.append(_img(buf.getvalue(), "Allan deviation with the observable Earth rate (fig. 1)"))
    env = _environment(data)
    if env is not None:
        figures.append(_img(session_plots.environment_figure(*env), "Temperature and stage angle over time"))
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(json.dumps(v) if isinstance(v, (dict, list)) else str(v))}</td></tr>"
                   for k, v in summary.items() if k not in ("config",))
    warn = summary.get("result", {}).get("warning")
    warning = f'<p style="background:#fff3cd;padding:8px"><b>Warning:</b> {html.escape(warn)}</p>\n' if warn else ""
    doc = f"""<!doctype html>
<html><head><meta charset="utf-8"><meta name="generator" content="{GENERATOR}">
<title>gyrocompass session {html.escape(str(data.store.dir.name))}</title>
<style>body{{font-family:sans-serif;max-width:960px;margin:2em auto}}table{{border-collapse:collapse}}
th,td{{border:1px solid #ccc;padding:4px 8px;text-align:left;vertical-align:top;font-size:13px}}
figure{{margin:1.5em 0}}img{{max-width:100%}}</style></head><body>
<h1>gyrocompass: {html.escape(data.name)} session</h1>
{warning}<table>{rows}</table>
{''.join(figures)}
</body></html>
"""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(doc, encoding="utf-8")
    summary_path.write_text(json.dumps(summary, indent=2, default=str), encoding="utf-8")
    return summary_path
