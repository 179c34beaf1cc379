"""``gyrocompass report``: one self-contained HTML file with the figures embedded, and a JSON
summary beside it.

What a reader needs first comes first: the warnings (the estimate's own, a session that did not
complete and how to resume it, lost samples), then the result with its units and sensible
digits, then how the run was made (protocol, rig, sensor, latitude, rate, seed, prior,
estimator, software version, the command line), then the figures: the protocol's own (fig. 5, 6,
7 or 1 of the paper), the dwell means, a decimated trace of the raw rate, and the temperature and
stage angle.

The report reads the session and writes only its two outputs: never into a session directory,
never over a file it did not write itself (its HTML carries a generator mark), and the summary
never over the HTML.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import shlex
from pathlib import Path
from typing import Any

import numpy as np

from gyrocompass.analysis.replay import replay_session
from gyrocompass.analysis.session_analyses import analyses_of
from gyrocompass.analysis.scoring import score
from gyrocompass.core.errors import InputError
from gyrocompass.core.records.decimation import MinMaxSeries
from gyrocompass.core.records.samples import CHANNEL_RATE, PHASE_DWELL
from gyrocompass.experiments.base import Figure
from gyrocompass.io.input_files import MAX_SMALL_FILE_BYTES
from gyrocompass.plots import session_plots
from gyrocompass.sessions.reader import Session, open_session

GENERATOR = "gyrocompass report"

#: The result's figures as the report shows them: label, unit, digits after the point.
RESULT_ROWS: tuple[tuple[str, str, str, int], ...] = (
    ("heading_deg", "heading of the stage zero", "deg", 2),
    ("heading_two_sigma_deg", "heading 2-sigma", "deg", 2),
    ("true_heading_deg", "true heading (simulated)", "deg", 2),
    ("error_deg", "error against the truth", "deg", 2),
    ("earth_rate_deg_s", "observable Earth rate", "deg/s", 6),
    ("earth_rate_two_sigma_deg_s", "Earth rate 2-sigma", "deg/s", 6),
    ("theoretical_earth_rate_deg_s", "theoretical Omega_e cos(lat)", "deg/s", 6),
    ("relative_error", "relative error", "", 3),
    ("estimator", "estimator", "", 0),
    ("pairs", "reversal pairs", "", 0),
    ("dwells", "dwells", "", 0),
    ("n_samples", "samples", "", 0),
    ("elapsed_s", "elapsed", "h", 2),
    ("ekf_heading_deg", "paper EKF: heading", "deg", 2),
    ("ekf_heading_two_sigma_deg", "paper EKF: 2-sigma", "deg", 2),
    ("batch_gn_heading_deg", "batch refit (eqs. 11-12): heading", "deg", 2),
    ("batch_gn_heading_two_sigma_deg", "batch refit: 2-sigma", "deg", 2),
    ("noise_two_sigma_deg", "2-sigma budget: gyro noise", "deg", 2),
    ("temperature_two_sigma_deg", "2-sigma budget: temperature", "deg", 2),
    ("stage_two_sigma_deg", "2-sigma budget: stage positioning", "deg", 3),
    ("fitted_latitude_deg", "latitude the data put it at", "deg", 1),
    ("fitted_latitude_two_sigma_deg", "fitted latitude 2-sigma", "deg", 1),
    ("ekf_mean_nis", "EKF mean NIS, later half", "", 2),
    ("ekf_nis_bound", "EKF NIS bound (99.9 %)", "", 2),
    ("quadrant_ambiguous", "quadrant ambiguous", "", 0),
    ("residual_sd_deg_s", "sine-fit residual", "deg/s", 6),
)


def _img(png: bytes, caption: str) -> str:
    return (f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{base64.b64encode(png).decode()}"/>'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _fmt(value: Any, unit: str, digits: int) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "-"
        if unit == "h":
            return f"{value / 3600:.{digits}f}"
        if unit == "deg/s" and digits >= 6:
            return f"{value:.4g}"
        return f"{value:.{digits}f}"
    return str(value)


def _table(rows: list[tuple[str, str, str]], cls: str) -> str:
    body = "".join(f"<tr><th>{html.escape(a)}</th><td>{html.escape(b)}</td><td>{html.escape(c)}</td></tr>"
                   for a, b, c in rows)
    return f'<table class="{cls}">{body}</table>'


def _current_names(result: dict[str, Any]) -> dict[str, Any]:
    """A result recorded before the JSON naming rule, under today's names (and units)."""
    out = dict(result)
    if "batch_gn_two_sigma_deg" in out:
        out.setdefault("batch_gn_heading_two_sigma_deg", out.pop("batch_gn_two_sigma_deg"))
    if isinstance(out.get("residual_sd_rad_s"), (int, float)):
        out.setdefault("residual_sd_deg_s", math.degrees(out.pop("residual_sd_rad_s")))
    return out


def _result_rows(result: dict[str, Any]) -> list[tuple[str, str, str]]:
    rows = []
    for key, label, unit, digits in RESULT_ROWS:
        if result.get(key) is not None:
            rows.append((label, _fmt(result[key], unit, digits), unit))
    tilt = result.get("tilt")
    if isinstance(tilt, dict) and isinstance(tilt.get("tilt_deg"), (int, float)):
        two = tilt.get("tilt_two_sigma_deg")
        text = f"{tilt['tilt_deg']:.3f}" + (f" +- {two:.3f}" if isinstance(two, (int, float)) else "")
        # a tilt inside its own 2-sigma has no direction to speak of
        level = isinstance(two, (int, float)) and tilt["tilt_deg"] <= two
        where = ", level within its uncertainty" if level else \
            f", toward stage angle {tilt.get('toward_stage_deg', math.nan):.0f} deg"
        rows.append(("rotation axis tilt (accelerometer, 2-sigma)", f"{text}{where}", "deg"))
        rows.append(("heading error the tilt causes uncompensated (up to)",
                     _fmt(float(tilt.get("heading_error_bound_deg", math.nan)), "deg", 2), "deg"))
        rows.append(("tilt compensated", _fmt(bool(tilt.get("compensated")), "", 0), ""))
    return rows


def _warnings(data: Session, summary: dict[str, Any]) -> list[str]:
    out = []
    result = summary.get("result") or {}
    for key in ("warning", "note"):
        if result.get(key):
            out.append(str(result[key]))
    status = data.status
    if not data.complete:
        out.append(f"This session ended {status}: its data up to the last step is kept, and "
                   f"'gyrocompass resume {data.store.dir}' continues it from there.")
    acq = summary.get("acquisition") or {}
    lost = {k: v for k, v in acq.items() if k in ("dropped_frames", "crc_errors", "duplicates") and v}
    if lost:
        out.append("acquisition lost data: " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in lost.items()))
    allan = summary.get("allan") or {}
    out.extend(str(w) for w in allan.get("warnings", []) or [])
    return out


def _utc(wall_time: Any) -> str:
    import datetime

    if not isinstance(wall_time, (int, float)):
        return ""
    return datetime.datetime.fromtimestamp(wall_time, datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S")


def _run_rows(data: Session) -> list[tuple[str, str, str]]:
    h = data.header
    cfg = data.experiment.config
    rig = h.get("rig", {})
    argv = h.get("argv") or []
    rows = [("protocol", data.name, ""), ("status", data.status, ""), ("session", str(data.store.dir), ""),
            ("session id", str(h.get("session", "")), ""),
            ("started", _utc(h.get("wall_time")), "UTC"),
            ("rig", str(rig.get("kind", "")) + (" (simulated)" if data.true_heading_deg is not None else ""), ""),
            ("sensor", cfg.sensor.name, ""), ("latitude", f"{cfg.latitude_deg:.4f}", "deg"),
            ("gyro sample rate", f"{cfg.sensor.sample_rate_hz:g}", "Hz"),
            ("dwell", f"{cfg.dwell_s:g}", "s"), ("settling", f"{cfg.settle_s:g}", "s"),
            ("time budget", f"{cfg.duration_s / 3600:g}", "h")]
    if "seed" in rig:
        rows.append(("seed", str(rig["seed"]), ""))
    for key, label in (("estimator", "estimator"), ("prior", "prior"), ("prior_heading_deg", "prior heading"),
                       ("prior_sd_deg", "prior 1-sigma"), ("known_heading_deg", "known heading of the stage zero"),
                       ("turns", "turns")):
        if hasattr(cfg, key):
            value = getattr(cfg, key)
            rows.append((label, f"{value:g}" if isinstance(value, float) else str(value), "deg" if key.endswith("_deg") else ""))
    versions = h.get("versions") or {}
    rows.append(("software", ", ".join(f"{k} {v}" for k, v in versions.items() if k != "platform"), ""))
    if argv:
        rows.append(("command line", shlex.join(["gyrocompass", *argv[1:]] if argv[0].endswith("gyrocompass") else argv), ""))
    return rows


def _environment(data: Session, max_points: int = 20000):
    ts, temps, angles = [], [], []
    for step in data.steps:
        rows = data.step_rows(step, ("time_s", "temperature_c", "stage_angle_deg", "channel"))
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


def _raw_rate(data: Session, columns: int = 800):
    """Every recorded dwell sample of the rate as its minimum, maximum and mean per time column
    (decimating by picking samples drew the quantisation steps, and lost the spikes), with the
    dwell means."""
    trace = MinMaxSeries(columns, first_width_s=0.01)
    t0 = None
    for step in data.steps:
        rows = data.step_rows(step, ("time_s", "rate_deg_s", "phase", "channel", "flags"))
        keep = (rows["channel"] == CHANNEL_RATE) & (rows["phase"] == PHASE_DWELL) & (rows["flags"] == 0)
        if t0 is None and np.any(keep):
            t0 = float(rows["time_s"][keep][0])
        trace.add(rows["time_s"][keep], rows["rate_deg_s"][keep])
    if t0 is None:
        return None
    c = trace.columns()
    dwells = [d for step in data.steps for d in step.dwells]
    return (np.array(c["t_s"]) - t0, np.array(c["min"]), np.array(c["max"]), np.array(c["mean"]),
            [0.5 * (d["t_start_s"] + d["t_end_s"]) - t0 for d in dwells], [d["rate_deg_s"] for d in dwells],
            [d["stage_angle_deg"] for d in dwells])


def _draw(figure: Figure) -> bytes:
    """A figure an experiment asked for (:class:`~gyrocompass.experiments.base.Figure`), drawn."""
    d = figure.data
    if figure.kind == "estimate":
        q = d["quantity"]
        if q.is_angle:
            return session_plots.heading_figure(d["t_s"], d["value"], d["sd"], d["reference"])
        return session_plots.earth_rate_figure(d["t_s"], d["value"], d["sd"], d["reference"], label=q.label,
                                               reference_label=q.reference_label, title=f"{q.label} against time")
    if figure.kind == "estimators":
        return session_plots.estimators_figure(d["by_estimator"], d["reference"])
    if figure.kind == "innovations":
        from scipy.special import chdtri  # the chi-square quantile, without importing scipy.stats (0.4 s)

        return session_plots.innovation_figure(d["t_s"], d["nis"], float(chdtri(d["dof"], 0.001)))
    if figure.kind == "sine":
        return session_plots.sweep_figure(d["positions_deg"], d["delta_deg_s"], d["heading_deg"], d["amplitude_deg_s"])
    raise ValueError(f"figure kind {figure.kind!r} is unknown")


def _experiment_figures(data: Session, summary: dict[str, Any]) -> list[tuple[bytes, str]]:
    """The experiment's own figures, from its steps' estimates and its result: the recorded one,
    or (a session that has not ended) a replay of the means its steps stored."""
    est = data.estimates()
    if not est:
        return []
    result = summary.get("result")
    if not result:
        try:
            result = replay_session(data.store.dir, stored_means=True, analyses=False)
        except InputError:
            result = {}
        summary["replay"] = result
    q = data.experiment.quantity
    reference = q.reference(result, data.true_heading_deg) if q is not None else None
    return [(_draw(f), f.caption) for f in data.experiment.figures(est, result, reference)]


def _head(path: Path) -> str:
    """The start of a file, where a report says it is one (not the whole file: --out may name a
    huge one by mistake)."""
    with open(path, "rb") as fh:
        return fh.read(2000).decode("utf-8", errors="replace")


def _check_outputs(session_dir: Path, out: Path) -> Path:
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"--out {out}: the report is HTML; give a .html name (its JSON summary goes beside it)")
    summary = out.with_suffix(".json")
    resolved = out.resolve()
    session = session_dir.resolve()
    if resolved.parent == session or session in resolved.parents:
        raise InputError(f"--out {out}: a report is never written into the session directory it reads")
    if out.exists() and (not out.is_file() or GENERATOR not in _head(out)):
        raise InputError(f"--out {out} exists and is not a gyrocompass report; remove it or choose another name")
    if summary.exists():
        # ours: it says it is a report's summary (an older report's says so by its report beside it);
        # a run's --json output has session and protocol keys too and must never be overwritten
        try:
            held = (json.loads(summary.read_text(encoding="utf-8"))
                    if summary.is_file() and summary.stat().st_size <= MAX_SMALL_FILE_BYTES else None)
            ours = isinstance(held, dict) and (held.get("generator") == GENERATOR or (
                "generator" not in held and {"session", "protocol"} <= set(held) and out.is_file()))
        except (ValueError, UnicodeDecodeError, TypeError):
            ours = False
        if not ours:
            raise InputError(f"--out {out}: its summary {summary} exists and is not a gyrocompass report's; "
                             "remove it or choose another name")
    return summary


STYLE = """body{font-family:system-ui,sans-serif;max-width:1000px;margin:2em auto;color:#222}
h1{font-size:1.5em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:0.5em 0}th,td{border:1px solid #ccc;padding:4px 10px;text-align:left;
vertical-align:top;font-size:13px}table.result td:nth-child(2){text-align:right;font-variant-numeric:tabular-nums}
th{background:#f6f6f6;font-weight:600}.warn{background:#fff3cd;border:1px solid #e0c060;padding:8px 12px;margin:0.6em 0}
figure{margin:1.2em 0}img{max-width:100%}figcaption{font-size:13px;color:#555}"""


def write_report(directory: str | os.PathLike[str], out_path: str | os.PathLike[str]) -> Path:
    """Write the report; returns the path of the JSON summary.

    Raises
    ------
    InputError
        For an output that is not ``.html``, lies in the session directory, or would overwrite a
        file the report did not write.
    """
    out = Path(out_path)
    data = open_session(directory)  # (first: what is wrong with the session is the first thing to say)
    summary_path = _check_outputs(Path(directory), out)
    cfg = data.experiment.config
    summary: dict[str, Any] = {
        "session": str(data.store.dir), "protocol": data.name, "status": data.status, "steps": len(data.steps),
        "sensor": cfg.sensor.name, "latitude_deg": cfg.latitude_deg,
        "config": {k: v for k, v in cfg.as_dict().items() if k != "sensor"},
        "versions": data.header.get("versions", {}), "argv": data.header.get("argv", []),
    }
    if data.end and data.end.result:
        summary["result"] = score(_current_names(data.end.result), data.true_heading_deg)
    if data.end and data.end.acquisition:
        summary["acquisition"] = data.end.acquisition
    rig = data.header.get("rig_description", {})
    if data.true_heading_deg is None and rig:  # real devices: what they said of themselves
        summary["rig"] = rig
    figures = [_img(*drawn) for drawn in _experiment_figures(data, summary)]
    for analysis in analyses_of(data):
        if data.steps:
            res = analysis.run(data)
            summary[analysis.name] = analysis.summary(res)
            figures.append(_img(*analysis.figure(res, data)))
    raw = _raw_rate(data)
    if raw is not None:
        figures.append(_img(session_plots.dwell_means_figure(raw[4], raw[5], raw[6]),
                            "Dwell means against time, by stage angle: what every estimate is made of"))
        figures.append(_img(session_plots.raw_rate_figure(raw[0], raw[1], raw[2], raw[3]),
                            "The recorded rate while dwelling, every sample: its least and largest value and its mean "
                            "per column (spikes stay visible)"))
    env = _environment(data)
    if env is not None:
        figures.append(_img(session_plots.environment_figure(*env), "Temperature and stage angle over time"))
    warnings = "".join(f'<div class="warn"><b>Warning:</b> {html.escape(w)}</div>' for w in _warnings(data, summary))
    result = summary.get("result") or {}
    result_html = _table(_result_rows(result), "result") if result else "<p>No result yet.</p>"
    for analysis in analyses_of(data):
        if summary.get(analysis.name):
            result_html += _table(analysis.rows(summary[analysis.name]), "result")
    doc = f"""<!doctype html>
<html><head><meta charset="utf-8"><meta name="generator" content="{GENERATOR}">
<title>gyrocompass {html.escape(data.name)} session {html.escape(str(data.store.dir.name))}</title>
<style>{STYLE}</style></head><body>
<h1>gyrocompass: {html.escape(data.name)} session {html.escape(str(data.store.dir.name))}</h1>
{warnings}
<h2>Result</h2>
{result_html}
<h2>How it was run</h2>
{_table(_run_rows(data), "run")}
<h2>Figures</h2>
{''.join(figures)}
<p style="font-size:12px;color:#777">Every figure above, in full, is in {html.escape(summary_path.name)} beside this file.</p>
</body></html>
"""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(doc, encoding="utf-8")
    summary_path.write_text(json.dumps({"generator": GENERATOR, **summary}, indent=2, default=str), encoding="utf-8")
    return summary_path
