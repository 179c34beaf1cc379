"""``gyrocompass emulate``: run the emulated lab (a VXM and an SCC1300-D02 bridge on ptys) and
write the hardware rig file that reaches it, so ``stage``, ``rig check`` and ``run --rig`` can be
tried through the real drivers without hardware."""

from __future__ import annotations

import time

import click


@click.command()
@click.option("--rig-out", required=True, type=click.Path(dir_okay=False), help="Where to write the rig file.")
@click.option("--latitude", "latitude_deg", type=float, default=61.449, show_default=True)
@click.option("--true-heading", "heading_deg", type=float, default=0.0, show_default=True,
              help="The true heading of the table's zero, deg.")
@click.option("--tilt", "tilt_deg", type=float, default=0.0, show_default=True, help="Tilt of the table's axis, deg.")
@click.option("--tilt-azimuth", "tilt_azimuth_deg", type=float, default=0.0, show_default=True,
              help="The heading the axis leans toward, deg.")
@click.option("--time-scale", type=click.FloatRange(min=1.0, max=1000.0), default=20.0, show_default=True,
              help="The table moves this many times faster than a real one.")
@click.option("--for", "run_for", default=None, help="Stop after this long (e.g. 10min); default: until Ctrl-C.")
def emulate(rig_out, latitude_deg, heading_deg, tilt_deg, tilt_azimuth_deg, time_scale, run_for):
    """Run an emulated lab until Ctrl-C: a VXM controller with a B5990TS table and an SCC1300-D02
    on the microcontroller bridge, each on a pseudo-terminal, the Earth turning under the table.

    It writes a hardware rig file for its two ports (--rig-out); every command that takes
    --rig (run, resume, rig check, stage) then talks to it through the real drivers, as to a real
    lab.  The gyro runs in real time, the table --time-scale times faster.
    """
    from pathlib import Path

    from gyrocompass.cli.params import check_finite_deg
    from gyrocompass.cli.params import parse_duration_s
    from gyrocompass.core.physics.earth import check_latitude_deg
    from gyrocompass.core.errors import InputError
    from gyrocompass.devices.emulators.lab import EmulatedLab

    for value, flag in ((latitude_deg, "--latitude"), (heading_deg, "--true-heading"), (tilt_deg, "--tilt"),
                        (tilt_azimuth_deg, "--tilt-azimuth")):
        check_finite_deg(value, flag)
    try:
        check_latitude_deg(latitude_deg)
    except ValueError as exc:
        raise InputError(f"--latitude: {exc}") from None
    if abs(tilt_deg) > 10:
        raise InputError(f"--tilt {tilt_deg} must lie within 10 deg of level")
    until = None if run_for is None else time.monotonic() + parse_duration_s(run_for, "--for")
    with EmulatedLab(latitude_deg=latitude_deg, heading_of_zero_deg=heading_deg, stage_tilt_deg=tilt_deg,
                     stage_tilt_azimuth_deg=tilt_azimuth_deg, time_scale=time_scale) as lab:
        Path(rig_out).write_text(lab.rig_toml())
        click.echo(f"emulated lab: VXM on {lab.vxm.port}, gyro bridge on {lab.bridge.port}; rig file {rig_out}; "
                   "Ctrl-C to stop", err=True)
        while until is None or time.monotonic() < until:
            time.sleep(0.2)
    return 0
