"""``gyrocompass run``, ``resume``, ``replay`` and ``report``."""

from __future__ import annotations

import json
import math
from typing import Any

import click

from gyrocompass.cli.params import carousel_options, EstimatorName, ExperimentName, parse_duration_s
from gyrocompass.sessions.documents import Document, StepDone


def _command_line() -> list[str]:
    from gyrocompass.cli.context import command_context

    return list(command_context().argv)


class ProgressSink:
    """A progress bar over simulated (or real) seconds: a lossy sink, shown only on a terminal."""

    critical = False
    wants_checkpoints = False

    def __init__(self, total_s: float, desc: str) -> None:
        from tqdm import tqdm

        from gyrocompass.cli.progress import show_progress

        self.bar = tqdm(total=max(1, round(total_s)), desc=desc, unit="s", unit_scale=True, delay=1.0, leave=False,
                        dynamic_ncols=True, disable=not show_progress(),
                        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} s [{elapsed}<{remaining}] {postfix}")
        self.done = 0

    def __call__(self, doc: Document) -> None:
        """Advance on every step."""
        if not isinstance(doc, StepDone):
            return
        target = min(round(doc.elapsed_s), self.bar.total)
        if target > self.done:
            self.bar.update(target - self.done)
            self.done = target
        if self.done >= self.bar.total:
            # the time is up; what follows (the result, the session's end) is said, not a bar at 100 %
            self.bar.set_postfix_str("the last step is done: computing the result", refresh=True)
        elif doc.status:
            self.bar.set_postfix_str(doc.status, refresh=False)

    def close(self) -> None:
        """Remove the bar."""
        self.bar.close()


def _scored(outcome: Any) -> dict[str, Any]:
    from gyrocompass.analysis.scoring import score
    from gyrocompass.sessions.reader import open_session

    res = dict(outcome.result)
    if outcome.session is not None and res:
        data = open_session(outcome.session, segments="none")
        res = score(res, data.true_heading_deg)
        if outcome.completed:
            from gyrocompass.analysis.session_analyses import analysis_summaries

            res.update(analysis_summaries(data))
    return res


def _emit(outcome: Any, as_json: bool) -> None:
    res = _scored(outcome)
    for key in ("warning", "note"):
        if res.get(key):
            click.echo(f"gyrocompass: warning: {res[key]}", err=True)
    if as_json:
        click.echo(json.dumps({"status": outcome.status, "session": str(outcome.session), **res}, allow_nan=False))
        return
    click.echo(f"session {outcome.session}: {outcome.status}")
    if res.get("heading_deg") is not None:
        line = f"heading of the stage zero {res['heading_deg']:.2f} +- {res['heading_two_sigma_deg']:.2f} deg (2-sigma)"
        if "true_heading_deg" in res:
            line += f"; truth {res['true_heading_deg']:.2f} deg, error {res['error_deg']:+.2f} deg"
        click.echo(line)
    if res.get("earth_rate_deg_s") is not None:
        click.echo(f"Earth rate {res['earth_rate_deg_s']:.4g} +- {res['earth_rate_two_sigma_deg_s']:.2g} deg/s (2-sigma); "
                   f"theoretical {res['theoretical_earth_rate_deg_s']:.4g} deg/s")
    if res.get("allan") and res["allan"].get("verdict"):
        click.echo(f"verdict: {res['allan']['verdict']['reason']}")
    for k in ("pairs", "dwells", "n_samples"):
        if k in res:
            click.echo(f"{k}: {res[k]}")


@click.command()
@click.argument("experiment", type=ExperimentName())
@click.option("--rig", default="sim", show_default=True,
              help="'sim', a simulated rig's TOML file ([rig], [truth], [stage], [environment]) or a hardware rig's "
                   "([rig] kind = \"hardware\", [stage], [gyro]).")
@click.option("--sensor", default=None, help="Sensor preset or TOML file of the rig's gyro (default scc1300-d02).")
@click.option("--filter-sensor", default=None,
              help="Tune the estimators with this sensor's noise model instead of the rig's (a mis-known gyro).")
@click.option("--latitude", "latitude_deg", type=float, default=None, help="Latitude, deg (default: the rig's, 61.449).")
@click.option("--true-heading", "true_heading_deg", type=float, default=None, help="Simulation: true heading of the stage zero, deg.")
@click.option("--initial-offset", "initial_offset_deg", type=float, default=None,
              help="Seek on a simulated rig: the stage zero's true offset from east, deg (default: the paper's 90).")
@click.option("--known-heading", "known_heading_deg", type=float, default=None,
              help="Earth-rate and characterize: the known heading of the stage zero (default: the simulation's truth).")
@click.option("--turns", type=click.Choice(["back-and-forth", "one-way"]), default=None,
              help="Earth-rate: N, E, S, W then back (default: no cable winds up) or clockwise for ever (the paper's).")
@click.option("--dwell", default=None, help="Dwell per position (default 5min).")
@click.option("--settle", default=None, help="Discarded after every move (default 10s).")
@click.option("--start-dwell", "start_dwell", default=None, help="Seek: the dwell of the pairs the estimator places itself to settle the quadrant (best's quarter-turn start), e.g. 40s (default: --dwell).")
@click.option("--duration", default=None, help="Length (default: seek 8h, earth-rate 16h, sweep 8h, characterize 2h).")
@click.option("--rate", "rate_hz", type=float, default=None, help="Gyro sample rate, Hz (default: the sensor's); below twice the sensor's bandwidth the bandwidth is lowered to the new Nyquist frequency, with a warning.")
@click.option("--estimator", type=EstimatorName(), default=None,
              help="Seek: the reported estimator (default best, i.e. gls; paper-ekf is the paper's EKF; one that "
                   "cannot steer lets the paper EKF steer).")
@click.option("--prior", type=click.Choice(["stated", "sweep"]), default=None,
              help="Seek: initial heading from a stated prior (default) or from a 360 deg sweep.")
@click.option("--prior-heading", "prior_heading_deg", type=float, default=None,
              help="Stated prior: believed heading of the stage zero, deg (default 90).")
@click.option("--prior-sd", "prior_sd_deg", type=float, default=None, help="Stated prior's 1-sigma, deg (default 45).")
@click.option("--stage-position-sd", "stage_position_sd_deg", type=float, default=None,
              help="The stage's random positioning error per move, deg, for the filter (default: the rig's).")
@click.option("--target-two-sigma", "target_two_sigma_deg", type=float, default=None, help="Seek: stop at this 2-sigma, deg.")
@click.option("--step", "step_deg", type=float, default=None, help="Sweep: between positions, deg (default 10).")
@click.option("--span", "span_deg", type=float, default=None,
              help="Sweep: from the first position to the last, deg (default 450, the paper's).")
@click.option("--positions", type=int, default=None, help="Indexing: positions evenly round the circle, 4, 8 or 16 (default 4).")
@carousel_options
@click.option("--tilt-compensation/--no-tilt-compensation", default=None,
              help="Remove what the rotation axis' tilt adds to each dwell, from the accelerometer's means "
                   "(default on where the rig has an accelerometer).")
@click.option("--seed", type=click.IntRange(min=0), default=None, help="Simulation seed (default 0).")
@click.option("--time-scale", "time_scale", type=float, default=None,
              help="Simulation: run at most this many times faster than real time (1: real time; default: as fast "
                   "as it computes); the session is the same, only the wall time changes.")
@click.option("--plan", "plan_path", default=None, type=click.Path(dir_okay=False),
              help="Seek or indexing: the dwell, settle, positions, budget and target of a plan file ('gyrocompass plan --out').")
@click.option("--session", "session_dir", required=True, type=click.Path(file_okay=False), help="Session directory (new).")
@click.option("--json", "as_json", is_flag=True, help="Final line: one JSON object with the result.")
@click.option("--view", "with_view", is_flag=True,
              help="Serve the live view of the session while it runs (a process of its own, read-only).")
@click.option("--port", "view_port", type=int, default=8765, show_default=True, help="--view: TCP port (0: any free one).")
@click.option("--host", "view_host", default="127.0.0.1", show_default=True, help="--view: address to listen on.")
def run(experiment, rig, sensor, filter_sensor, latitude_deg, true_heading_deg, initial_offset_deg, known_heading_deg,
        turns, dwell, settle, start_dwell, duration, rate_hz, estimator, prior, prior_heading_deg, prior_sd_deg, stage_position_sd_deg,
        target_two_sigma_deg, step_deg, span_deg, positions, turn_rate_deg_s, segment_deg, travel_deg, tilt_compensation, seed, time_scale, plan_path, session_dir, as_json,
        with_view, view_port, view_host):
    """Run an experiment on a rig, recording a crash-safe session."""
    from gyrocompass.cli.configs import (durations, experiment_config, hardware_config, is_simulated_rig, plan_flags,
                                          sim_rig_config)
    from gyrocompass.cli.params import check_finite_deg
    from gyrocompass.core.errors import InputError
    from gyrocompass.devices.rig_kinds import rig_true_heading_deg
    from gyrocompass.experiments.registry import experiment_class
    from gyrocompass.io.sensor_files import load_sensor
    from gyrocompass.sessions.runner import run_session

    for value, flag in ((true_heading_deg, "--true-heading"), (initial_offset_deg, "--initial-offset"),
                        (prior_heading_deg, "--prior-heading"), (known_heading_deg, "--known-heading"),
                        (prior_sd_deg, "--prior-sd"), (stage_position_sd_deg, "--stage-position-sd"),
                        (step_deg, "--step"), (span_deg, "--span")):
        check_finite_deg(value, flag)
    if plan_path is not None:
        planned = plan_flags(plan_path, experiment, {"--dwell": dwell, "--settle": settle, "--duration": duration,
                                                     "--target-two-sigma": target_two_sigma_deg,
                                                     "--positions": positions}, at_planned_time=False)
        dwell, settle, duration = planned["dwell"], planned["settle"], planned["duration"]
        target_two_sigma_deg, positions = planned["target_two_sigma_deg"], planned["positions"]
        turn_rate_deg_s = planned["turn_rate_deg_s"] if turn_rate_deg_s is None else turn_rate_deg_s
        latitude_deg = planned["latitude_deg"] if latitude_deg is None else latitude_deg
    if time_scale is not None and not (math.isfinite(time_scale) and time_scale > 0):
        raise InputError(f"--time-scale {time_scale:g}: give a finite number > 0 (1: real time)")
    if true_heading_deg is not None and initial_offset_deg is not None:
        raise InputError("--true-heading and --initial-offset both set the true heading; give one")
    kind = experiment_class(experiment)
    if initial_offset_deg is not None and not kind.truth_from_east:
        raise InputError(f"--initial-offset does not apply to {experiment}; use --true-heading")
    # the seek starts believing the stage zero points east; the truth is offset from that
    offset = 90.0 if initial_offset_deg is None else initial_offset_deg
    heading = true_heading_deg if initial_offset_deg is None else 90.0 - offset
    rig_config: Any
    if not is_simulated_rig(rig):
        rig_config = hardware_config(rig, sensor=sensor, latitude_deg=latitude_deg, ignored={
            "--true-heading": true_heading_deg, "--initial-offset": initial_offset_deg, "--seed": seed, "--rate": rate_hz,
            "--time-scale": time_scale})
        if kind.needs_known_heading and known_heading_deg is None:
            raise InputError(f"{experiment} on real hardware needs --known-heading (the stage zero's heading from "
                             "true north, deg)")
    else:
        rig_config = sim_rig_config(rig, sensor=sensor, rate_hz=rate_hz, latitude_deg=latitude_deg, seed=seed,
                                    heading_of_zero_deg=heading,
                                    default_heading_of_zero_deg=90.0 - offset if kind.truth_from_east else 0.0)
    times, shown = durations(dwell, settle, duration)
    if times["duration_s"] is None:
        times["duration_s"] = kind.default_duration_s
    values: dict[str, Any] = {**times, "latitude_deg": latitude_deg, "prior": prior, "prior_heading_deg": prior_heading_deg,
                              "prior_sd_deg": prior_sd_deg, "estimator": estimator, "target_two_sigma_deg": target_two_sigma_deg,
                              "stage_position_sd_deg": stage_position_sd_deg, "known_heading_deg": known_heading_deg,
                              "turns": turns, "tilt_compensation": tilt_compensation, "step_deg": step_deg,
                              "span_deg": span_deg, "positions": positions, "turn_rate_deg_s": turn_rate_deg_s,
                              "segment_deg": segment_deg, "travel_deg": travel_deg,
                              "start_dwell_s": None if start_dwell is None else parse_duration_s(start_dwell, "--start-dwell")}
    if filter_sensor is not None:
        spec = load_sensor(filter_sensor)
        values["sensor"] = spec.at_rate(rig_config.sensor.sample_rate_hz)
    if kind.needs_known_heading and known_heading_deg is None:
        values["known_heading_deg"] = rig_true_heading_deg(rig_config)
    config = experiment_config(experiment, rig_config, values, shown)
    if "dwell_s" not in config.unused and config.settle_s > config.dwell_s:
        click.echo(f"gyrocompass: warning: the settling ({config.settle_s:g} s) is longer than the dwell "
                   f"({config.dwell_s:g} s): most of the run is thrown away; settle only as long as the stage needs",
                   err=True)
    if not with_view and (view_port != 8765 or view_host != "127.0.0.1"):
        raise InputError("--port and --host are the live view's: give --view too")
    from gyrocompass.cli.view_cmd import start_view, stop_view

    viewer = start_view(session_dir, view_host, view_port) if with_view else None
    bar = ProgressSink(config.duration_s, experiment)
    outcome = None
    try:
        outcome = run_session(kind(config), rig_config, session_dir, argv=_command_line(), sinks=[bar],
                              time_scale=time_scale)
    finally:
        bar.close()
        if viewer is not None:
            stop_view(viewer, graceful=outcome is not None)
    _emit(outcome, as_json)
    return 0


@click.command()
@click.argument("session_dir", type=click.Path(file_okay=False))
@click.option("--set-aside", is_flag=True, help="Move a torn last manifest line aside (kept) and continue.")
@click.option("--json", "as_json", is_flag=True)
def resume(session_dir, set_aside, as_json):
    """Continue an interrupted session from its last completed step."""
    from gyrocompass.sessions.runner import resume_session

    bar = ProgressSink(0, "resume")
    try:
        outcome = resume_session(session_dir, set_aside=set_aside, sinks=[bar])
    finally:
        bar.close()
    for note in outcome.notes:
        click.echo(f"set aside: {note}", err=True)
    _emit(outcome, as_json)
    return 0


@click.command()
@click.argument("session_dir", type=click.Path(file_okay=False))
@click.option("--estimator", type=EstimatorName(), default=None,
              help="Re-estimate with this estimator (default: the session's own).")
@click.option("--settle", default=None, help="Discard this much more of every dwell's start (e.g. 30s).")
@click.option("--sensor", default=None, help="Tune the estimators with this sensor's noise model instead.")
@click.option("--stored-means", is_flag=True,
              help="Use the dwell means stored in the records instead of recomputing them from the samples (fast).")
@click.option("--tilt-compensation/--no-tilt-compensation", default=None,
              help="Compensate the rotation axis' tilt or not (default: as the session did).")
@click.option("--json", "as_json", is_flag=True)
def replay(session_dir, estimator, settle, sensor, stored_means, tilt_compensation, as_json):
    """Re-run the estimation on a session's recorded samples, without hardware."""
    from gyrocompass.analysis.replay import replay_session
    from gyrocompass.io.sensor_files import load_sensor

    extra = 0.0 if settle is None else parse_duration_s(settle, "--settle", allow_zero=True)
    spec = None
    if sensor is not None:
        spec = load_sensor(sensor)
    res = replay_session(session_dir, estimator=estimator, extra_settle_s=extra, sensor=spec, stored_means=stored_means,
                         tilt_compensation=tilt_compensation)
    if res.get("warning"):
        click.echo(f"gyrocompass: warning: {res['warning']}", err=True)
    if as_json:
        click.echo(json.dumps(res, allow_nan=False))
    else:
        for k, v in res.items():
            if not isinstance(v, (list, dict)) and k != "warning":
                click.echo(f"{k}: {v}")
    return 0


@click.command()
@click.argument("session_dir", type=click.Path(file_okay=False))
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False), help="The HTML report (.html).")
def report(session_dir, out_path):
    """Write a self-contained HTML report (figures embedded) and a JSON summary beside it."""
    from gyrocompass.analysis.report import write_report

    summary_path = write_report(session_dir, out_path)
    click.echo(f"report written to {out_path}; summary {summary_path}")
    return 0
