"""``gyrocompass allan``: Allan analysis and gyrocompassing verdict of recordings."""

from __future__ import annotations

import json
import math

import click

from gyrocompass.cli.params import check_plot_path, parse_duration_s
from gyrocompass.core.allan.kinds import ANGLE_KINDS, DEFAULT_CONFIDENCE, KINDS
from gyrocompass.core.conventions import ANGLE_UNIT_OF_RATE
from gyrocompass.core.errors import InputError
from gyrocompass.sessions import is_session_dir


#: The column of a session's directory among ``allan``'s inputs (its dwell samples)
_SESSION = object()


def _parse_taus(text: str):
    t = text.strip().lower()
    if t in ("octave", "decade") or t.endswith("perdecade"):
        return t
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--taus {text!r}: use octave, decade, Nperdecade or a comma-separated list of seconds") from None
    if not values:
        raise InputError("--taus: the list of taus is empty")
    return values


def _parse_kinds(text: str) -> tuple[str, ...]:
    kinds = tuple(k.strip().lower() for k in text.split(",") if k.strip())
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise InputError(f"--deviation {text!r}: unknown {', '.join(bad) or '(none)'}; allowed: {','.join(KINDS)}")
    return kinds


def _fmt(v, spec=".4g") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _duration_text(seconds: float) -> str:
    if seconds >= 2 * 86400:
        return f"{seconds / 86400:.3g} days"
    if seconds >= 2 * 3600:
        return f"{seconds / 3600:.3g} h"
    return f"{seconds / 60:.3g} min"


def _sci(v) -> str:
    """A deviation in four significant figures, the same width in every row."""
    return "-" if v is None or not math.isfinite(v) else f"{v:.3e}"


def _parse_window(text: str | None) -> tuple[float, float | None] | None:
    if text is None:
        return None
    if ":" not in text:
        text = text + ":"
    a, _, b = text.partition(":")
    start = parse_duration_s(a, "--window start", allow_zero=True) if a.strip() else 0.0
    end = parse_duration_s(b, "--window end") if b.strip() else None
    if end is not None and end <= start:
        raise InputError(f"--window {text}: its end must come after its start")
    return start, end


def _write_csv(path: str, results) -> None:
    from gyrocompass.io.allan_results import write_deviation_csv

    try:
        write_deviation_csv(path, results)
    except OSError as exc:
        raise InputError(f"--csv {path}: cannot write ({exc.strerror})") from None


def _print_table(res) -> None:
    rec = res.recording
    d = res.as_dict()
    click.echo(f"{rec.path}  column {rec.column}  ({rec.n_samples} samples at {rec.rate_hz:g} Hz, {rec.units})")
    click.echo(f"mean rate (the bias, with the Earth rate's share): {res.allan.mean_rate:.6g} {rec.units}")
    head = f"{'tau (s)':>11} {'alpha':>5}"
    for kind in res.kinds:
        unit = ANGLE_UNIT_OF_RATE[rec.units] if kind in ANGLE_KINDS else rec.units
        head += f"  {kind.upper() + ' (' + unit + ')':>16} {'ci low':>10} {'ci high':>10}"
    click.echo(head)
    for i, tau in enumerate(res.allan.taus_s):
        row = f"{tau:11.4g} {int(res.allan.alpha[i]):5d}"
        for kind in res.kinds:
            dev = res.allan[kind]
            row += f"  {_sci(float(dev.value[i])):>16} {_sci(float(dev.ci_low[i])):>10} {_sci(float(dev.ci_high[i])):>10}"
        click.echo(row)
    click.echo(f"intervals: {100 * res.allan.confidence:.1f} % chi-square with Greenhall's equivalent degrees of freedom")
    noise = d["noise"]  # in the channel's own names and units (an accelerometer's in m/s^2)
    if noise is not None:
        click.echo(f"noise terms (read-off from the OADEV slopes | weighted fit of the {noise['model']} model):")
        from gyrocompass.analysis.allan_analysis import noise_term_rows

        for label, left, right in noise_term_rows(noise):
            click.echo(f"  {label:42s} {left:48s} | {right}")
        click.echo(f"  model: {noise['model']} (chi-square test, 99.9 %); it lies within {noise['misfit_max_sd']:.1f} "
                   f"interval half-widths of the curve (rms {noise['misfit_rms_sd']:.1f}, worst at tau "
                   f"{noise['misfit_at_tau_s']:g} s)")
        reached = "" if noise["floor_reached"] else " (floor not reached: the curve still falls at the longest tau)"
        floor = (noise["floor_m_s2"], "m/s^2") if "floor_m_s2" in noise else (noise["floor_deg_s"], "deg/s")
        click.echo(f"  best bias averaging time {noise['tau_min_s']:g} s, Allan floor {floor[0]:.3g} {floor[1]}{reached}")
    if res.verdict is not None:
        v = res.verdict
        word = {"can": "CAN gyrocompass", "cannot": "CANNOT gyrocompass",
                "inconclusive": "INCONCLUSIVE: the record cannot tell"}[v.status]
        click.echo(f"verdict at latitude {v.latitude_deg:g} deg: {word}. {v.reason}.")
        if v.record_needed_s is not None:
            click.echo(f"  a record of about {_duration_text(v.record_needed_s)} would decide")
        tenth = f"{v.tenth_tau_s:g} s" if v.tenth_tau_s is not None else "never within the record"
        click.echo(f"  deviation falls to a tenth of the observable rate at tau: {tenth}")
        if v.heading_two_sigma_deg is not None:
            click.echo(
                f"  two-position estimate: {v.reversal_pairs} reversal pairs of {v.dwell_s:g} s dwells in "
                f"{v.duration_s / 3600:g} h give a heading 2-sigma of about {v.heading_two_sigma_deg:.3g} deg"
            )
    o = d["outliers"]
    if o["flagged"]:
        click.echo(f"outliers: {o['count']} spikes flagged (first at samples {o['first_indices'][:5]})")
    for w in res.warnings:
        click.echo(f"warning: {w}", err=True)


@click.command()
@click.argument("paths", nargs=-1, required=True, type=click.Path())
@click.option("--column", default=None,
              help="Rate column(s), by name or 0-based index, comma-separated for several, or 'all' for every gyro and "
                   "accelerometer column [default: every column whose name declares a rate unit].")
@click.option("--rate", "rate_hz", type=float, default=None, help="Sampling rate in Hz (when there is no time column).")
@click.option("--units", default=None, help="Rate unit: deg/s, rad/s, deg/h or mdeg/s (default: from the column name).")
@click.option("--input", "input_kind", type=click.Choice(["rate", "phase"]), default="rate", show_default=True,
              help="phase: the column is the integrated angle (deg for deg/s, rad for rad/s, ...), differenced to rate.")
@click.option("--deviation", "deviation", default="oadev", show_default=True,
              help="Comma-separated: oadev,adev,mdev,hdev,ohdev,tdev (an angle: tau MDEV / sqrt 3),totdev.")
@click.option("--taus", default="octave", show_default=True, help="octave, decade, Nperdecade or a list of seconds T1,T2,...")
@click.option("--latitude", "latitude_deg", type=float, default=None, help="Latitude in degrees for the gyrocompassing verdict.")
@click.option("--confidence", type=float, default=DEFAULT_CONFIDENCE, show_default=True, help="Two-sided confidence of the intervals.")
@click.option("--window", default=None, metavar="START:END",
              help="Analyse only this stretch, times from the first sample (10min: skips a warm-up; :2h; 1h:3h).")
@click.option("--split-gaps", is_flag=True, help="Analyse the pieces between the time column's gaps one by one.")
@click.option("--csv", "csv_path", default=None, type=click.Path(dir_okay=False),
              help="Write the deviation table as CSV: one row per input and tau, each deviation with its interval and EDF.")
@click.option("--kalibr", "kalibr_path", default=None, type=click.Path(dir_okay=False),
              help="Write the gyro noise as Kalibr/imu_utils IMU YAML (rad/s/sqrt(Hz), rad/s^2/sqrt(Hz)).")
@click.option("--plot", "plot_path", default=None, type=click.Path(dir_okay=False), help="Write a log-log plot (PNG).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object per input (a list when several).")
def allan(paths, column, rate_hz, units, input_kind, deviation, taus, latitude_deg, confidence, window, split_gaps,
          csv_path, kalibr_path, plot_path, as_json):
    """Allan analysis of gyro rate recordings, with the gyrocompassing verdict at --latitude."""
    from gyrocompass.analysis.allan_analysis import characterize_recording, start_analyses
    from gyrocompass.cli.progress import progress_bar
    from gyrocompass.io.recordings import list_rate_columns, open_recording, recording_pieces
    from gyrocompass.io.spill import decoded_once

    kinds = _parse_kinds(deviation)
    tau_spec = _parse_taus(taus)
    check_plot_path(plot_path)
    window = _parse_window(window)
    if not (0.0 < confidence < 1.0):
        raise InputError(f"--confidence {confidence} must lie in (0, 1)")
    if latitude_deg is not None and not (math.isfinite(latitude_deg) and -90.0 <= latitude_deg <= 90.0):
        raise InputError(f"--latitude {latitude_deg} deg is outside [-90, 90]")
    results = []
    jobs = []
    for path in paths:
        if is_session_dir(path):  # a session's directory: its dwells
            if column not in (None, "rate_deg_s") or units not in (None, "deg/s") or input_kind != "rate" or rate_hz:
                raise InputError(f"{path}: a session's dwells are its gyro's rate in deg/s at its own rate; leave --column, --units, "
                                 "--rate and --input out")
            jobs.append((path, _SESSION))
        elif column == "all":  # every gyro and accelerometer column
            jobs += [(path, c) for c in list_rate_columns(path, accelerometers=True)]
        elif column is not None and "," in column:
            jobs += [(path, c.strip()) for c in column.split(",") if c.strip()]
        elif column is None and len(list_rate_columns(path)) > 1:
            jobs += [(path, c) for c in list_rate_columns(path)]  # every rate column, one analysis each
        else:
            jobs.append((path, column))
    pieces = []
    for path, col in jobs:
        if col is _SESSION:
            from gyrocompass.analysis.session_analyses import static_session_recording

            rec = static_session_recording(path)
        else:
            rec = open_recording(path, column=col, units=units, rate_hz=rate_hz)
            rec.source = decoded_once(rec.source)  # the analysis reads it several times over
        if input_kind == "phase":
            from gyrocompass.core.records.sources import PhaseToRateSource

            rec.source = PhaseToRateSource(rec.source, rec.rate_hz)
        start_s, end_s = window if window is not None else (0.0, None)
        try:
            kept, skipped = recording_pieces(rec, start_s=start_s, end_s=end_s, split_gaps=split_gaps)
        except ValueError as exc:
            raise InputError(f"{rec.path}: {exc}") from None
        for a, b in skipped:
            click.echo(f"warning: {rec.path}: samples {a} to {b} ({b - a}) are too few to analyse; left out", err=True)
        pieces += kept
    first_sd = start_analyses(pieces[0].source) if pieces else None
    for k, rec in enumerate(pieces):
        path = rec.path
        with progress_bar(rec.n_samples, f"allan {path.split('/')[-1]} {rec.column}") as tick:
            results.append(
                characterize_recording(
                    rec, kinds=kinds, taus=tau_spec, latitude_deg=latitude_deg, confidence=confidence, progress=tick,
                    noise_sd=first_sd if k == 0 else None,
                )
            )
    # the results first: a plot that cannot be written must not lose the analysis
    if as_json:
        docs = [r.as_dict() for r in results]
        click.echo(json.dumps(docs, allow_nan=False))  # a list, whatever the number of analyses
        for r in results:
            for w in r.warnings:
                click.echo(f"warning: {r.recording.path}: {w}", err=True)
    else:
        for i, r in enumerate(results):
            if i:
                click.echo("")
            _print_table(r)
    if csv_path:
        _write_csv(csv_path, results)
        click.echo(f"deviation table written to {csv_path}", err=True)
    if kalibr_path:
        from gyrocompass.io.kalibr_yaml import kalibr_yaml

        try:
            text = kalibr_yaml(results)
        except ValueError as exc:
            raise InputError(f"--kalibr: {exc}") from None
        try:
            with open(kalibr_path, "w", encoding="utf-8") as fh:
                fh.write(text)
        except OSError as exc:
            raise InputError(f"--kalibr {kalibr_path}: cannot write ({exc.strerror})") from None
        click.echo(f"Kalibr IMU YAML written to {kalibr_path}", err=True)
    if plot_path and any(r.recording.quantity != "rate" for r in results):
        raise InputError("--plot draws gyro deviations; leave the accelerometer columns out of a plotted call "
                         "(the results above are complete)")
    if plot_path:
        from gyrocompass.plots.allan_plot import plot_allan

        plot_allan(results, plot_path, latitude_deg=latitude_deg)
        click.echo(f"plot written to {plot_path}", err=True)
    return 0
