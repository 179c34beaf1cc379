"""``gyrocompass plan``: the schedule (a seek's or indexing's) that reaches a target 2-sigma soonest
for this gyro and this stage, what limits it, and (``--verify N``) what a Monte Carlo of it
measures."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import click

from gyrocompass.cli.params import check_latitude, parse_duration_s
from gyrocompass.core.conventions import MAX_ANGLE_DEG
from gyrocompass.core.errors import InputError


def _stage_motion(rig: str | None, slew_deg_s: float | None, accel_deg_s2: float | None, travel_deg: float):
    """The stage's profile and ring-down: a simulated rig's [stage] (the built-in one by
    default), with --slew-deg-s / --accel-deg-s2 over it; a hardware rig's file needs both.
    A hardware stage's ring-down is the built-in one's (unless --settle says otherwise), and its
    controller says a move is done at its motion's end.  With the simulated stage that
    ``--verify`` runs the plan on: that one, or for hardware the built-in one at the profile given."""
    from gyrocompass.cli.configs import BUILTIN_RIG, read_rig_file
    from gyrocompass.core.estimation.planning import StageMotion
    from gyrocompass.devices.rig_kinds import rig_kind
    from gyrocompass.devices.sim.sim_rig import SimRigFile
    from gyrocompass.devices.sim.stage import StageSpec

    stage = StageSpec()
    turns_at_speed = True
    simulated = True  # (a hardware stage's controller says a move is done at its motion's end)
    if rig is not None and rig != BUILTIN_RIG:
        kind, tables = read_rig_file(rig)
        simulated = rig_kind(kind).simulated
        if not rig_kind(kind).simulated and isinstance(tables.get("stage"), dict):
            from gyrocompass.devices.hardware.hardware_rig import STAGE_DRIVERS, check_driver_table, stage_turns_at_speed

            try:
                turns_at_speed = stage_turns_at_speed(check_driver_table(tables["stage"], STAGE_DRIVERS,
                                                                         f"--rig {rig} [stage]"))
            except ValueError as exc:
                raise InputError(str(exc)) from None
        if rig_kind(kind).simulated:
            try:
                stage = SimRigFile.from_tables(tables, f"--rig {rig}").stage
            except ValueError as exc:
                raise InputError(str(exc)) from None
        elif slew_deg_s is None or accel_deg_s2 is None:
            raise InputError(f"--rig {rig} is real hardware, whose file does not say how fast the stage turns: give "
                             "--slew-deg-s and --accel-deg-s2 (and --settle)")
    try:
        stage = replace(stage, speed_deg_s=stage.speed_deg_s if slew_deg_s is None else slew_deg_s,
                        accel_deg_s2=stage.accel_deg_s2 if accel_deg_s2 is None else accel_deg_s2)
        return StageMotion(stage.speed_deg_s, stage.accel_deg_s2,
                           stage.settle_amplitude_deg, stage.settle_time_constant_s, stage.settle_frequency_hz,
                           turns_at_speed=turns_at_speed, travel_deg=travel_deg,
                           done_after_motion_s=stage.done_after_motion_s if simulated else 0.0), stage
    except ValueError as exc:
        raise InputError(f"--slew-deg-s/--accel-deg-s2: {exc}") from None


def _hours(s: float | None) -> str:
    return "not within the budget" if s is None else f"{s / 3600:.3g} h"


def _verify(plan_doc: dict[str, Any], spec, latitude_deg: float, runs: int, seed: int, stage) -> dict[str, Any]:
    """A Monte Carlo of the winner on the simulated lab with the planned stage (uniform starts,
    the planned dwell and settle, for the planned time): its summary's figures, as
    ``montecarlo`` gives them."""
    from gyrocompass.campaigns.in_memory import measure
    from gyrocompass.devices.sim.sim_rig import SimRigConfig
    from gyrocompass.devices.sim.world import Truth
    from gyrocompass.experiments.registry import experiment_class

    from gyrocompass.io.plan_files import measuring_duration_s

    kind = experiment_class(plan_doc["protocol"])
    duration = measuring_duration_s(plan_doc)
    extra = {k: plan_doc[k] for k in ("positions", "turn_rate_deg_s") if plan_doc.get(k) is not None}
    cfg = kind.config_type(latitude_deg=latitude_deg, sensor=spec, dwell_s=plan_doc["dwell_s"],
                           settle_s=plan_doc["settle_s"], duration_s=duration, **extra)
    summary = measure(plan_doc["protocol"], cfg, SimRigConfig(sensor=spec, truth=Truth(latitude_deg, 0.0), stage=stage),
                      runs, seed=seed)
    entry = next(iter(summary["estimators"].values()))  # the reported estimator's (the only one scored)
    return {"runs": runs, "duration_s": duration, "engine": summary["engine"],
            **{k: entry[k] for k in ("runs_with_estimate", "elapsed_median_s", "final_abs_error_p95_deg",
                                     "final_two_sigma_median_deg", "coverage_two_sigma")}}


@click.command()
@click.option("--sensor", default=None, help="Preset or sensor TOML file [default: scc1300-d02].")
@click.option("--allan", "allan_json", default=None, type=click.Path(dir_okay=False),
              help="JSON written by 'gyrocompass allan --json': plan for that gyro's measured noise.")
@click.option("--latitude", "latitude_deg", type=float, required=True, help="Latitude, deg.")
@click.option("--target-two-sigma", "target_two_sigma_deg", type=float, required=True,
              help="The heading 2-sigma to reach, deg.")
@click.option("--budget", default="8h", show_default=True, help="The longest run considered.")
@click.option("--rig", default=None, help="The rig file whose stage turns the gyro (default: the simulated rig's).")
@click.option("--slew-deg-s", "slew_deg_s", type=float, default=None, help="The stage's top speed, deg/s.")
@click.option("--accel-deg-s2", "accel_deg_s2", type=float, default=None, help="The stage's acceleration, deg/s^2.")
@click.option("--settle", default=None, help="Settling after a move (default: from the stage's ring-down).")
@click.option("--protocol", "protocols", multiple=True, default=(),
              help="Search only this protocol (seek, indexing, carousel; repeat for more; default: all).")
@click.option("--travel", "travel_deg", type=float, default=360.0, show_default=True,
              help="Carousel: how far the stage may turn before it turns back (the cable's travel), deg; 0: one way "
                   "without end (a slip ring).")
@click.option("--top", type=click.IntRange(min=1), default=5, show_default=True, help="How many schedules to show.")
@click.option("--verify", "verify_runs", type=click.IntRange(min=0, max=100_000), default=0,
              help="Measure the winner with this many simulated runs (uniform random starts).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="--verify: campaign seed.")
@click.option("--out", "out_path", default=None, type=click.Path(dir_okay=False), help="Write the winner (TOML) for 'run --plan'.")
@click.option("--json", "as_json", is_flag=True, help="Print the plan as one JSON object.")
def plan(sensor, allan_json, latitude_deg, target_two_sigma_deg, budget, rig, slew_deg_s, accel_deg_s2, settle,
         protocols, travel_deg, top, verify_runs, seed, out_path, as_json):
    """The schedule (seek, indexing or carousel) that reaches the target 2-sigma soonest, with what limits it."""
    from gyrocompass.core.estimation.noise_model import NoiseModel
    from gyrocompass.core.estimation.planning import plan_schedules
    from gyrocompass.experiments.registry import planned_experiments
    from gyrocompass.io.allan_results import noise_model_from_allan_json
    from gyrocompass.io.sensor_files import load_sensor

    check_latitude(latitude_deg)
    if not (math.isfinite(target_two_sigma_deg) and 0 < target_two_sigma_deg < 180):
        raise InputError(f"--target-two-sigma {target_two_sigma_deg:g}: give a 2-sigma between 0 and 180 deg")
    budget_s = parse_duration_s(budget, "--budget")
    if budget_s > 100 * 3600:
        raise InputError(f"--budget {budget}: a plan looks at most 100 h ahead")
    settle_s = None if settle is None else parse_duration_s(settle, "--settle", allow_zero=True)
    if out_path is not None and Path(out_path).suffix.lower() != ".toml":
        raise InputError(f"--out {out_path}: a plan is written as TOML (.toml)")
    if not (math.isfinite(travel_deg) and (travel_deg == 0 or 180 <= travel_deg <= MAX_ANGLE_DEG)):
        raise InputError(f"--travel {travel_deg:g}: give 0 (one way without end) or 180 to {MAX_ANGLE_DEG:g} deg")
    searched = planned_experiments()
    unknown = [p for p in protocols if p not in searched]
    if unknown:
        raise InputError(f"--protocol {unknown[0]}: a plan searches {', '.join(searched)}")
    if protocols:
        searched = {p: searched[p] for p in protocols}
    stage, stage_spec = _stage_motion(rig, slew_deg_s, accel_deg_s2, travel_deg)
    if not stage.turns_at_speed and all(s == "constant-rate" for s in searched.values()):
        raise InputError(f"--protocol carousel: the stage of --rig {rig} cannot be told a speed, so it cannot turn at a "
                         "constant rate; plan a seek or indexing")
    base = load_sensor(sensor or "scc1300-d02")
    model = (noise_model_from_allan_json(allan_json, base, base_chosen=sensor is not None) if allan_json
             else NoiseModel(base))
    try:
        result = plan_schedules(model, stage, latitude_deg=latitude_deg, target_two_sigma_deg=target_two_sigma_deg,
                                budget_s=budget_s, settle_s=settle_s, protocols=searched)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if not result.candidates:
        raise InputError(f"--budget {budget}: no schedule fits (a reversal pair needs two dwells and their moves)")
    best = result.candidates[0]
    doc: dict[str, Any] = {"sensor": model.spec.name, **result.as_dict()}
    doc["candidates"] = doc["candidates"][:top]
    winner = {"protocol": best.protocol, "positions": best.positions, "turn_rate_deg_s": best.turn_rate_deg_s,
              "dwell_s": best.dwell_s,
              "settle_s": round(best.settle_s, 3),
              "duration_s": result.budget_s, "target_two_sigma_deg": result.target_two_sigma_deg,
              "expected_time_s": best.time_to_target_s, "sensor": model.spec.name, "latitude_deg": result.latitude_deg}
    if verify_runs:
        if best.time_to_target_s is None:
            raise InputError("--verify: the best schedule does not reach the target within the budget; nothing to verify")
        doc["verify"] = _verify(winner, model.spec, latitude_deg, verify_runs, seed, stage_spec)
    if out_path is not None:
        if best.time_to_target_s is None:
            end = (f"{best.two_sigma_at_budget_deg:.3g} deg at its end" if best.two_sigma_at_budget_deg < 180.0
                   else "no heading information at its end")
            raise InputError(f"--out: the best schedule does not reach {target_two_sigma_deg:g} deg within the budget "
                             f"({end}); lengthen --budget")
        from gyrocompass.io.plan_files import write_plan

        write_plan(out_path, winner, [f"gyrocompass plan: {model.spec.name} at {latitude_deg:g} deg, 2-sigma "
                                      f"{target_two_sigma_deg:g} deg",
                                      f"'gyrocompass run {best.protocol} --plan THIS' runs it"])
    reached = best.time_to_target_s is not None
    doc["reaches_target"] = reached
    if as_json:
        click.echo(json.dumps(doc, allow_nan=False))
        return 0 if reached else _unreached(best, target_two_sigma_deg, budget_s, result.white_limit_s)
    click.echo(f"{model.spec.name} at {latitude_deg:g} deg: 2-sigma {target_two_sigma_deg:g} deg; white-noise limit "
               f"(axis held at east the whole time) {_hours(result.white_limit_s)}")
    waits = f", says it is done {stage.done_after_motion_s:.3g} s after" if stage.done_after_motion_s else ""
    click.echo(f"stage: 180-deg slew {stage.slew_s(180.0):.3g} s{waits}, settle {best.settle_s:.3g} s")
    click.echo(f"{'protocol':>15} {'dwell':>7} {'dead':>7} {'time to target':>15} {'2-sigma at budget':>18}  x dead  "
               "x flicker  x quadrant  x off east  limited by")
    for c in result.candidates[:top]:
        f = lambda v: "  -" if not math.isfinite(v) else f"{v:4.2f}"  # noqa: E731
        name = (c.protocol if c.positions is None else f"{c.protocol} {c.positions}") + (
            "" if c.turn_rate_deg_s is None else f" {c.turn_rate_deg_s:g}/s")
        end = f"{c.two_sigma_at_budget_deg:16.3g} deg" if c.two_sigma_at_budget_deg < 180.0 else f"{'-':>20}"
        click.echo(f"{name:>15} {c.dwell_s:6.0f}s {c.dead_time_s:6.1f}s {_hours(c.time_to_target_s):>15} "
                   f"{end}  {f(c.dead_time_factor):>6}  {f(c.flicker_factor):>8}  "
                   f"{f(c.quadrant_factor):>9}  {f(c.off_east_factor):>10}  {c.limited_by}")
    click.echo("Cramer-Rao bounds of each schedule under the sensor's full noise model; the factors multiply the "
               "white-noise limit")
    if "verify" in doc:
        v = doc["verify"]
        click.echo(f"verified: {v['runs']} simulated runs for {_hours(v['duration_s'])} ({v['engine']} engine): p95 of the error "
                   f"{v['final_abs_error_p95_deg']:.3g} deg, median 2-sigma {v['final_two_sigma_median_deg']:.3g} deg, "
                   f"coverage {100 * v['coverage_two_sigma']:.1f} %")
    if out_path is not None:
        click.echo(f"plan written to {out_path}; run it with: gyrocompass run {best.protocol} --plan {out_path} --session DIR")
    return 0 if reached else _unreached(best, target_two_sigma_deg, budget_s, result.white_limit_s)


def _unreached(best, target_deg: float, budget_s: float, white_limit_s: float) -> int:
    """No schedule reaches the target within the budget: said in one line (after the table, which
    shows how far each gets), exit 2."""
    end = (f"the best reaches {best.two_sigma_at_budget_deg:.3g} deg" if best.two_sigma_at_budget_deg < 180.0
           else "none has a heading at its end")
    click.echo(f"gyrocompass: error: no schedule reaches a 2-sigma of {target_deg:g} deg within the {_hours(budget_s)} "
               f"budget ({end}; the white-noise limit alone needs {_hours(white_limit_s)}): lengthen --budget, "
               "relax --target-two-sigma or choose a better gyro", err=True)
    return 2
