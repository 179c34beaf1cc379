"""``gyrocompass predict``: attainable heading accuracy before any hardware is bought."""

from __future__ import annotations

import json
import math

import click

from gyrocompass.cli.params import ExperimentName, check_latitude, check_plot_path, parse_duration_s
from gyrocompass.core.errors import InputError


@click.command()
@click.option("--sensor", default=None,
              help="Preset or sensor TOML file [default: scc1300-d02]. With --allan, only its temperature coefficient is used.")
@click.option("--allan", "allan_json", default=None, type=click.Path(dir_okay=False),
              help="JSON written by 'gyrocompass allan --json': use that gyro's measured noise.")
@click.option("--latitude", "latitude_deg", type=float, required=True, help="Latitude, deg.")
@click.option("--protocol", type=ExperimentName(predicted=True), default="seek", show_default=True,
              help="The experiment, as 'gyrocompass run' names it: seek (two positions, once at east), "
                   "earth-rate (N, E, S, W) or sweep.")
@click.option("--dwell", default="5min", show_default=True, help="Dwell per position (90s, 5min, ...).")
@click.option("--dead-time", "dead_time", default="20s", show_default=True, help="Slew plus settling per move.")
@click.option("--duration", default="8h", show_default=True, help="Time budget.")
@click.option("--stage-position-sd", "stage_position_sd_deg", type=float, default=0.005, show_default=True,
              help="Random positioning error of the stage per move, deg.")
@click.option("--plot", "plot_path", default=None, type=click.Path(dir_okay=False), help="Write the curves (PNG).")
@click.option("--json", "as_json", is_flag=True, help="Print the prediction as one JSON object.")
def predict(sensor, allan_json, latitude_deg, protocol, dwell, dead_time, duration, stage_position_sd_deg, plot_path, as_json):
    """Predict the heading 2-sigma over time, the time to 5, 2 and 1 deg and the optimal dwell."""
    from gyrocompass.core.estimation.noise_model import NoiseModel
    from gyrocompass.core.estimation.prediction import predict_accuracy
    from gyrocompass.experiments.registry import experiment_class
    from gyrocompass.io.allan_results import noise_model_from_allan_json
    from gyrocompass.io.sensor_files import load_sensor

    check_latitude(latitude_deg)
    check_plot_path(plot_path)
    dwell_s = parse_duration_s(dwell, "--dwell")
    dead_s = parse_duration_s(dead_time, "--dead-time", allow_zero=True)
    duration_s = parse_duration_s(duration)
    if not (math.isfinite(stage_position_sd_deg) and 0 <= stage_position_sd_deg < 10):
        raise InputError(f"--stage-position-sd {stage_position_sd_deg} deg must lie within 0..10 deg")
    base = load_sensor(sensor or "scc1300-d02")
    model = (noise_model_from_allan_json(allan_json, base, base_chosen=sensor is not None) if allan_json
             else NoiseModel(base))
    try:
        pred = predict_accuracy(model, latitude_deg=latitude_deg, schedule=experiment_class(protocol).prediction_schedule,
                                protocol=protocol, dwell_s=dwell_s,
                                dead_time_s=dead_s, duration_s=duration_s, stage_position_sd_deg=stage_position_sd_deg)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    doc = pred.as_dict()
    doc["sensor"] = model.spec.name
    if plot_path:
        from gyrocompass.plots.prediction_plot import plot_prediction

        plot_prediction(pred, plot_path, title=f"{model.spec.name}, {protocol}, {latitude_deg:g} deg")
    for note in pred.notes:
        click.echo(f"gyrocompass: note: {note}", err=True)
    if as_json:
        click.echo(json.dumps(doc, allow_nan=False))
        return 0
    click.echo(f"{model.spec.name}: {protocol} at latitude {latitude_deg:g} deg, dwell {dwell_s:g} s, "
               f"dead time {dead_s:g} s, budget {duration_s / 3600:g} h")
    step = max(1, len(pred.times_s) // 12)
    quarter, white = pred.quarter_turn_start_cramer_rao_two_sigma_deg, pred.white_limit_two_sigma_deg
    click.echo(f"{'time_h':>8} {'2-sigma deg':>12} {'CRB 2-sigma':>12} {'Allan form':>11}"
               + (f" {'CRB best start':>15}" if quarter else "") + (f" {'white limit':>12}" if white else ""))
    def cell(v: float, width: int) -> str:
        return f"{'-':>{width}}" if not (v < 180.0) else f"{v:{width}.3f}"  # 180 deg or more: no information

    for i in list(range(0, len(pred.times_s), step)) + ([len(pred.times_s) - 1] if (len(pred.times_s) - 1) % step else []):
        click.echo(f"{pred.times_s[i] / 3600:8.2f} {cell(pred.heading_two_sigma_deg[i], 12)} "
                   f"{cell(pred.cramer_rao_two_sigma_deg[i], 12)} {cell(pred.allan_two_sigma_deg[i], 11)}"
                   + (f" {cell(quarter[i], 15)}" if quarter else "") + (f" {cell(white[i], 12)}" if white else ""))
    for target, t in pred.time_to_two_sigma_s.items():
        crb_t = pred.cramer_rao_time_to_two_sigma_s[target]
        fmt = lambda v: "not within the budget" if v is None else f"{v / 3600:.2f} h"  # noqa: E731
        click.echo(f"time to {target} deg (2-sigma): {fmt(t)} (Cramer-Rao: {fmt(crb_t)})")
    click.echo(f"optimal dwell {pred.optimal_dwell_s:.0f} s for this dead time (white + flicker closed form "
               f"{pred.optimal_dwell_white_flicker_s:.0f} s)")
    if pred.steady_state_two_sigma_deg is not None:
        click.echo(f"Riccati steady state (eq. 10): {pred.steady_state_two_sigma_deg:.3f} deg 2-sigma")
    if pred.earth_rate_two_sigma_deg_s:
        click.echo(f"Earth-rate 2-sigma after {pred.times_s[-1] / 3600:.2f} h: {pred.earth_rate_two_sigma_deg_s[-1]:.3g} deg/s")
    for k, v in pred.sources.items():
        click.echo(f"  {k}: {v}")
    return 0
