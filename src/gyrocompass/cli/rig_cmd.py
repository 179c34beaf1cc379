"""``gyrocompass rig check RIG.toml``: connect, identify, measure, and say what is wrong."""

from __future__ import annotations

import json

import click


#: the one-minute physical check of the accelerometer's mapping (specific force: an axis raised
#: by e reads +sin e g, so raising the end the sensing axis points to must raise a_x)
MANUAL_CHECK = ("raise the end of the plate the gyro's sensing axis points to by a few millimetres (a coin under "
                "that side): the rig's a_x must rise, and raising its left side must raise a_y; if either falls, "
                "correct accel_along / accel_up in the rig file's [gyro]")


@click.group()
def rig() -> None:
    """Check a rig's devices."""


@rig.command()
@click.argument("rig_file")
@click.option("--seconds", type=click.FloatRange(min=0.5, max=600), default=5.0, show_default=True,
              help="Gyro samples to read, s.")
@click.option("--angles", type=click.IntRange(min=4, max=36), default=4, show_default=True,
              help="Stage angles round a turn for the tilt of the axis.")
@click.option("--latitude", "latitude_deg", type=float, default=None, help="Latitude, deg (default: the rig file's).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of the lines.")
def check(rig_file, seconds, angles, latitude_deg, as_json):
    """Connect to each device, identify it, read the gyro, turn the stage +10 deg and back, and
    measure the tilt of the rotation axis with the accelerometer.  The report goes to stdout; if
    anything is wrong, one line naming every problem goes to stderr and the exit code is 2.

    Works on a simulated rig file too (kind = "sim"), where the same checks run on the simulator.
    """
    from gyrocompass.cli.configs import BUILTIN_RIG, hardware_config, read_rig_file, sim_rig_config
    from gyrocompass.core.conventions import AccelAxes
    from gyrocompass.devices.hardware.acquisition import HardwareClock, StreamAccelerometer
    from gyrocompass.devices.hardware.hardware_rig import accel_axes, open_gyro, open_stage
    from gyrocompass.devices.interfaces import DeviceError
    from gyrocompass.devices.sim.sim_rig import SimRig
    from gyrocompass.experiments.rig_check import check_gyro, check_level, check_stage

    from gyrocompass.devices.rig_kinds import rig_kind

    kind, _tables = (BUILTIN_RIG, {}) if rig_file == BUILTIN_RIG else read_rig_file(rig_file, label="rig file")
    found: dict = {"rig": rig_file, "kind": kind}
    problems: list[str] = []
    closers = []
    if not rig_kind(kind).simulated:
        config = hardware_config(rig_file, sensor=None, latitude_deg=latitude_deg, ignored={})
        clock = HardwareClock()
        stage = gyro = accel = None
        if config.stage is not None:
            try:
                stage = open_stage(config.stage)
                closers.append(stage.close)
                found["stage_device"] = stage.describe()
            except DeviceError as exc:
                problems.append(f"stage: {exc}")
        if config.gyro is not None:
            try:
                gyro = open_gyro(config.gyro, clock)
                closers.append(gyro.close)
                found["gyro_device"] = gyro.describe()
                if getattr(gyro, "has_accelerometer", False):
                    axes = accel_axes(config.gyro)
                    accel = StreamAccelerometer(gyro, clock, axes)
                    found["accel_axes"] = {**axes.describe(), "source": "rig file" if any(
                        k in _tables.get("gyro", {}) for k in ("accel_along", "accel_up")) else "default (SCC1300-D02)",
                        "manual_check": MANUAL_CHECK}
            except DeviceError as exc:
                problems.append(f"gyro: {exc}")
        latitude = config.latitude_deg
    else:
        sim_config = sim_rig_config(rig_file, sensor=None, rate_hz=None, latitude_deg=latitude_deg, seed=None,
                                    heading_of_zero_deg=None)
        sim = SimRig(sim_config)
        closers.append(sim.close)
        clock, stage, gyro, accel = sim.clock, sim.stage, sim.gyro, sim.accelerometer
        found.update(stage_device=stage.describe(), gyro_device=gyro.describe(),
                     accel_axes={**AccelAxes().describe(), "source": "simulator",
                                 "manual_check": MANUAL_CHECK})
        latitude = sim_config.latitude_deg
    try:
        for name, run in (("gyro", lambda: check_gyro(gyro, clock, seconds) if gyro else None),
                          ("stage_move", lambda: check_stage(stage) if stage else None),
                          ("level", lambda: check_level(stage, accel, latitude, angles=angles, clock=clock)
                           if stage and accel else None)):
            try:
                result = run()
            except DeviceError as exc:
                problems.append(f"{name.replace('_', ' ')}: {exc}")
                continue
            if result is not None:
                found[name] = result
    finally:
        for close in reversed(closers):
            close()
    if "stage_move" in found and not found["stage_move"]["ok"]:
        m = found["stage_move"]
        problems.append(f"stage: turned to {m['turned_to_deg']:.3f} and back to {m['back_deg']:.3f} deg from "
                        f"{m['start_deg']:.3f}: the read-back does not follow the commands")
    if "level" in found and not found["level"]["ok"]:
        lv = found["level"]
        problems.append(f"level: the rotation axis leans {lv['tilt_deg']:.3f} deg (toward stage angle "
                        f"{lv['toward_stage_deg']:.0f} deg): up to {lv['heading_error_bound_deg']:.2f} deg of heading "
                        "error through the vertical Earth rate; level the stage")
    flagged = found.get("gyro", {}).get("flagged")
    if flagged:
        problems.append(f"gyro: flagged samples {flagged}")
    found["problems"] = problems
    if as_json:
        click.echo(json.dumps(found, default=str))
    else:
        _print(found, latitude)
    if not problems:
        return 0
    # the report above is the check's output; that it failed is said like every other error: one
    # line on stderr and exit 2
    click.echo(f"gyrocompass: error: rig check found {len(problems)} problem(s): {'; '.join(problems)}", err=True)
    return 2


def _print(found: dict, latitude: float) -> None:
    st, gy = found.get("stage_device"), found.get("gyro_device")
    if st:
        click.echo(f"stage: {st.get('kind')} {st.get('port', '')}".rstrip())
    if gy:
        ident = gy.get("identity") or (f"IC_ID {gy['ic_id']:#x}" if gy.get("ic_id") is not None else "")
        click.echo(f"gyro: {gy.get('kind')} via {gy.get('path', 'simulation')} {ident}".rstrip())
        if "unconfirmed" in str(gy.get("temperature_scale", "")):
            click.echo("gyro: the temperature scale is unconfirmed; set temp_offset_lsb and temp_lsb_per_c in the rig file")
    g = found.get("gyro")
    if g:
        line = f"gyro: {g['samples']} samples"
        if "rate_hz" in g:
            line += (f" at {g['rate_hz']:.1f} Hz (nominal {g['nominal_rate_hz']:g}; interval jitter "
                     f"{g['interval_jitter_ms']:.3f} ms, longest {g['max_interval_ms']:.2f} ms)")
        if "mean_rate_deg_s" in g:
            line += f"; mean {g['mean_rate_deg_s']:+.4f} deg/s, noise {g['noise_rms_deg_s']:.4f} deg/s RMS"
        if "temperature_c" in g:
            line += f"; {g['temperature_c']:.1f} degC"
        click.echo(line)
    m = found.get("stage_move")
    if m:
        click.echo(f"stage: +10 deg read back {m['turned_to_deg'] - m['start_deg']:+.2f}, back to {m['back_deg']:.2f} deg: "
                   f"{'ok' if m['ok'] else 'WRONG'}")
    ax = found.get("accel_axes")
    if ax:
        click.echo(f"accelerometer axes ({ax['source']}): part {ax['along_sensing_axis']} along the sensing axis, "
                   f"{ax['left']} to its left, {ax['up']} up; readings are specific force (+1 g up at rest)")
        click.echo(f"accelerometer check: {ax['manual_check']}")
    lv = found.get("level")
    if lv:
        sd = f" +- {lv['tilt_sd_deg']:.3f}" if lv.get("tilt_sd_deg") is not None else ""
        # a lean inside two of its standard uncertainties has no direction to speak of
        level = lv.get("tilt_sd_deg") is not None and lv["tilt_deg"] <= 2 * lv["tilt_sd_deg"]
        where = "level within its uncertainty" if level else f"toward stage angle {lv['toward_stage_deg']:.0f} deg"
        click.echo(f"level: the rotation axis leans {lv['tilt_deg']:.3f}{sd} deg, {where} ({len(lv['angles_deg'])} "
                   f"angles): up to {lv['heading_error_bound_deg']:.2f} deg of heading error at {latitude:g} deg latitude")
    for p in found["problems"]:
        click.echo(f"problem: {p}")
    if not found["problems"]:
        click.echo("no problem found")
