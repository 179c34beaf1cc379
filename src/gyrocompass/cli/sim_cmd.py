"""``gyrocompass simulate`` and ``gyrocompass sensors``."""

from __future__ import annotations

import json
import os

import click

from gyrocompass.cli.params import check_latitude, parse_duration_s
from gyrocompass.core.errors import InputError


@click.command()
@click.option("--sensor", required=True, help="Preset name (gyrocompass sensors list) or a sensor TOML file.")
@click.option("--latitude", "latitude_deg", type=float, required=True, help="Latitude, deg.")
@click.option("--heading", "heading_deg", type=float, default=90.0, show_default=True,
              help="True heading of the sensing axis, deg clockwise from north.")
@click.option("--duration", required=True, help="Length: 90s, 5min, 2h ...")
@click.option("--rate", "rate_hz", type=float, default=None, help="Sample rate, Hz (default: the sensor's); below twice the sensor's bandwidth the bandwidth is lowered to the new Nyquist frequency, with a warning.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of every random draw.")
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False), help="Output recording (.parquet).")
def simulate(sensor, latitude_deg, heading_deg, duration, rate_hz, seed, out_path):
    """Write a static recording of a simulated gyro (Parquet, readable by 'gyrocompass allan')."""
    from gyrocompass import __version__
    from gyrocompass.cli.params import check_finite_deg
    from gyrocompass.cli.progress import progress_bar
    from gyrocompass.devices.sim.sim_rig import make_sim_rig
    from gyrocompass.devices.sim.world import Truth
    from gyrocompass.experiments.static import record_static
    from gyrocompass.io.recording_writer import RecordingWriter
    from gyrocompass.io.sensor_files import load_sensor

    duration_s = parse_duration_s(duration)
    check_latitude(latitude_deg)
    check_finite_deg(heading_deg, "--heading")
    if not out_path.endswith((".parquet", ".pq")):
        raise InputError(f"--out {out_path}: recordings are Parquet; use a .parquet name")
    spec = load_sensor(sensor)
    if rate_hz is not None:
        from gyrocompass.cli.configs import sensor_at_rate

        spec = sensor_at_rate(spec, rate_hz)
    try:
        truth = Truth(latitude_deg=latitude_deg, heading_of_zero_deg=heading_deg)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    rig = make_sim_rig(spec, truth, seed=seed)
    meta = {
        "kind": "static recording",
        "simulated": True,
        "version": __version__,
        "seed": seed,
        "latitude_deg": latitude_deg,
        "duration_s": duration_s,
        "sensor": spec.as_dict(),
        "truth": truth.as_dict(),
        "rig": rig.describe(),
    }
    _check_room(out_path, duration_s * spec.sample_rate_hz)
    try:
        writer = RecordingWriter(out_path, meta)
    except OSError as exc:
        raise InputError(f"--out {out_path}: cannot be written ({exc.strerror or exc})") from None
    try:
        with progress_bar(int(duration_s), f"simulate {spec.name}", unit="s") as tick:
            n = record_static(rig, duration_s, writer, progress=lambda s: tick(int(round(s))))
        writer.close()
    except OSError as exc:
        writer.abort()
        raise InputError(f"--out {out_path}: writing failed ({exc.strerror or exc}); nothing was left behind") from None
    except BaseException:
        writer.abort()
        raise
    click.echo(f"{out_path}: {n} samples of {spec.name} at {spec.sample_rate_hz:g} Hz ({duration_s:g} s), seed {seed}")
    return 0


#: Bytes a recorded sample takes at most on disk (four columns, zstd; measured about 3.2 for the
#: quantised paper gyro): the size estimate errs on the large side.
BYTES_PER_SAMPLE_MAX = 12.0


def _check_room(out_path: str, n_samples: float) -> None:
    """Refuse, before writing, a recording that will not fit where it goes."""
    import shutil

    parent = os.path.dirname(os.path.abspath(out_path))
    if not os.path.isdir(parent):
        raise InputError(f"--out {out_path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(f"--out {out_path}: the directory {parent} is not writable")
    need = n_samples * BYTES_PER_SAMPLE_MAX
    free = shutil.disk_usage(parent).free
    if need > free:
        raise InputError(f"--out {out_path}: {n_samples:.3g} samples need up to {need / 1e9:.3g} GB and {parent} has "
                         f"{free / 1e9:.3g} GB free: shorten --duration or lower --rate")
    if need > 1e9:
        click.echo(f"gyrocompass: writing {n_samples:.3g} samples, up to {need / 1e9:.3g} GB", err=True)


@click.group()
def sensors():
    """Sensor presets and files."""


@sensors.command("list")
@click.option("--json", "as_json", is_flag=True, help="Every preset's validated fields, as one JSON list.")
def sensors_list(as_json):
    """List the shipped presets (the fields: docs/sensor-files.md)."""
    from gyrocompass.io.sensor_files import load_sensor, preset_names

    if as_json:
        click.echo(json.dumps([load_sensor(name).as_dict() for name in preset_names()]))
        return
    for name in preset_names():
        s = load_sensor(name)
        wander = (f", Gauss-Markov bias {s.gm_bias_sd_deg_s * 3600:.3g} deg/h over {s.gm_bias_tau_s:g} s"
                  if s.gm_bias_sd_deg_s > 0 else "")
        click.echo(f"{name:12s} ARW {s.arw_deg_rth:g} deg/sqrt(h), bias instability {s.bias_instability_deg_h:g} deg/h"
                   f"{wander}, {s.sample_rate_hz:g} Hz  {s.description}")


@sensors.command("show")
@click.argument("name")
@click.option("--json", "as_json", is_flag=True, help="The validated spec as JSON.")
def sensors_show(name, as_json):
    """Show a preset (its TOML, with sources) or a sensor file, validated."""
    from gyrocompass.io.sensor_files import load_sensor, preset_names, preset_text

    spec = load_sensor(name)
    if as_json:
        click.echo(json.dumps(spec.as_dict()))
    elif name in preset_names():
        click.echo(preset_text(name).rstrip())
    else:
        for k, v in spec.as_dict().items():
            click.echo(f"{k} = {v!r}")
