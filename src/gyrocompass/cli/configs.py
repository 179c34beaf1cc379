"""From the options of ``gyrocompass run`` (and a rig file) to typed configurations.

This is the one place that knows the flags: it parses their strings, builds the experiment's
and the rig's configurations from Python values, and turns a configuration's error on a field
into one line naming the flag.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

from gyrocompass.cli.params import check_finite_deg, parse_duration_s
from gyrocompass.core.errors import InputError
from gyrocompass.devices.hardware.hardware_rig import HardwareRigConfig, hardware_rig_config
from gyrocompass.devices.rig_kinds import RIG_KINDS, RigConfig, rig_kind
from gyrocompass.devices.sim.sim_rig import SimRigConfig, SimRigFile
from gyrocompass.experiments.base import ConfigError, ExperimentConfig
from gyrocompass.experiments.registry import experiment_class
from gyrocompass.io import rig_files
from gyrocompass.io.sensor_files import load_sensor

#: Configuration fields and the flags that set them.
FLAGS = {
    "latitude_deg": "--latitude", "dwell_s": "--dwell", "settle_s": "--settle", "duration_s": "--duration",
    "stage_position_sd_deg": "--stage-position-sd", "prior": "--prior", "prior_heading_deg": "--prior-heading",
    "prior_sd_deg": "--prior-sd", "estimator": "--estimator", "target_two_sigma_deg": "--target-two-sigma",
    "known_heading_deg": "--known-heading", "sensor": "--filter-sensor", "seed": "--seed", "turns": "--turns",
    "step_deg": "--step", "span_deg": "--span", "tilt_compensation": "--tilt-compensation", "positions": "--positions",
    "start_dwell_s": "--start-dwell", "turn_rate_deg_s": "--turn-rate", "segment_deg": "--segment",
    "travel_deg": "--travel",
}
def read_rig_file(path: str, *, label: str = "--rig") -> tuple[str, dict[str, Any]]:
    """The rig kind and the tables of a rig file, its kind one the rig registry has a driver for
    (:func:`gyrocompass.io.rig_files.read_rig_file`; InputError in one line)."""
    return rig_files.read_rig_file(path, label=label, kinds=tuple(RIG_KINDS))


#: ``--rig`` without a file: the simulated rig with every default
BUILTIN_RIG = "sim"
DEFAULT_SENSOR = "scc1300-d02"
DEFAULT_LATITUDE_DEG = 61.449


def flag_error(exc: ConfigError, shown: dict[str, str]) -> InputError:
    """A configuration error as one line about the flag that set the field."""
    flag = FLAGS.get(exc.field, exc.field)
    value = shown.get(exc.field, str(exc.value))
    return InputError(f"{flag} {value} {exc.requirement}")


def sensor_at_rate(spec, rate_hz: float):
    """The sensor sampled at ``--rate`` (:meth:`~gyrocompass.core.physics.gyro_model.GyroSpec.at_rate`),
    with a one-line warning where its bandwidth had to be lowered: ``run`` and ``simulate``."""
    import click

    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"--rate {rate_hz} Hz must be > 0")
    try:
        out = spec.at_rate(rate_hz)
    except ValueError as exc:
        raise InputError(f"--rate {rate_hz:g} Hz: {exc}") from None
    if out.bandwidth_hz < spec.bandwidth_hz:
        click.echo(f"gyrocompass: warning: --rate {rate_hz:g} Hz is below twice {spec.name}'s {spec.bandwidth_hz:g} Hz "
                   f"bandwidth: its bandwidth is lowered to {out.bandwidth_hz:g} Hz (as its decimation filter would), "
                   "which lowers the noise of each sample but not the angle random walk", err=True)
    return out


def sim_rig_config(rig: str, *, sensor: str | None, rate_hz: float | None, latitude_deg: float | None, seed: int | None,
                   heading_of_zero_deg: float | None, default_heading_of_zero_deg: float = 0.0) -> SimRigConfig:
    """The simulated rig: ``--rig sim`` or a rig file, with the command line's explicit choices.

    ``rate_hz`` replaces the sensor's sample rate (:func:`sensor_at_rate`).
    """
    if rig == BUILTIN_RIG:
        rig_file = SimRigFile.from_tables({}, BUILTIN_RIG)
    else:
        kind, tables = read_rig_file(rig)
        if not rig_kind(kind).simulated:
            raise InputError(f"--rig {rig}: [rig] kind={kind!r} is real hardware; this command simulates (give 'sim' "
                             "or a simulated rig's file)")
        try:
            rig_file = SimRigFile.from_tables(tables, f"--rig {rig}")
        except ValueError as exc:
            raise InputError(str(exc)) from None
    spec = load_sensor(sensor or rig_file.rig.sensor)
    if rate_hz is not None:
        spec = sensor_at_rate(spec, rate_hz)
    if latitude_deg is not None:
        check_finite_deg(latitude_deg, "--latitude")
    try:
        return rig_file.config(spec, seed=seed, latitude_deg=latitude_deg, heading_of_zero_deg=heading_of_zero_deg,
                               default_heading_of_zero_deg=default_heading_of_zero_deg)
    except ValueError as exc:
        text = str(exc)
        if text.startswith("latitude_deg="):
            raise InputError(f"--latitude {text.split('=', 1)[1]}") from None
        raise InputError(f"rig: {text}") from None


def is_simulated_rig(rig: str) -> bool:
    """Whether ``--rig`` is the built-in simulated rig or a file of a simulated kind (the rig
    registry says which kinds simulate)."""
    return rig == BUILTIN_RIG or rig_kind(read_rig_file(rig)[0]).simulated


def hardware_config(rig: str, *, sensor: str | None, latitude_deg: float | None, ignored: dict[str, Any]) -> HardwareRigConfig:
    """The hardware rig of a rig file, with the command line's sensor file and latitude.

    ``ignored`` maps flags that only a simulated rig takes to their values; any given is an error.
    """
    given = [flag for flag, value in ignored.items() if value is not None]
    if given:
        raise InputError(f"{given[0]} applies to a simulated rig only; --rig {rig} is real hardware")
    if latitude_deg is not None:
        check_finite_deg(latitude_deg, "--latitude")
    _kind, tables = read_rig_file(rig)
    try:
        return hardware_rig_config(tables, f"--rig {rig}", sensor=load_sensor(sensor) if sensor else None,
                                   load_sensor=load_sensor, latitude_deg=latitude_deg)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def experiment_config(name: str, rig_config: RigConfig, values: dict[str, Any], shown: dict[str, str]) -> ExperimentConfig:
    """The experiment's configuration from the given values (None: the default).

    The latitude and the stage's positioning error default to the rig's; the filter's sensor
    to the rig's simulated one.

    Raises
    ------
    InputError
        One line naming the flag, for a value the configuration refuses or a flag it has no use for.
    """
    cls = experiment_class(name).config_type
    names = {f.name for f in fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in values.items():
        if value is None:
            continue
        if key not in names or key in cls.unused:
            raise InputError(f"{FLAGS.get(key, key)} does not apply to {name}; leave it out")
        kwargs[key] = value
    kwargs.setdefault("latitude_deg", rig_config.latitude_deg)
    kwargs.setdefault("stage_position_sd_deg", rig_config.stage_position_sd_deg)
    if "sensor" not in kwargs:
        kwargs["sensor"] = getattr(rig_config, "sensor")
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        raise flag_error(exc, shown) from None


def durations(dwell: str | None, settle: str | None, duration: str | None) -> tuple[dict[str, Any], dict[str, str]]:
    """The duration flags in seconds (None where not given), and the text given for each."""
    out: dict[str, Any] = {}
    shown: dict[str, str] = {}
    for key, text, flag, zero in (("dwell_s", dwell, "--dwell", False), ("settle_s", settle, "--settle", True),
                                  ("duration_s", duration, "--duration", False)):
        if text is None:
            out[key] = None
            continue
        out[key] = parse_duration_s(text, flag, allow_zero=zero)
        shown[key] = f"{out[key]:g} s" if key == "duration_s" else text
    return out, shown


def plan_flags(path: str, experiment: str, given: dict[str, Any], *, at_planned_time: bool) -> dict[str, Any]:
    """What a plan file (``gyrocompass plan --out``) sets for ``experiment``, as its command line
    would: ``dwell``, ``settle`` and ``duration`` as duration strings, ``target_two_sigma_deg``,
    ``positions`` and ``latitude_deg`` (None where the plan says nothing).

    The duration is the plan's budget with its target, where the experiment stops at a target;
    else, or ``at_planned_time`` (a campaign measuring the plan), the planned time to the target.

    Raises
    ------
    InputError
        For a plan of another experiment, a flag of ``given`` (flag: value) that the plan sets
        too, or a plan that never reached its target where its time is needed.
    """
    from gyrocompass.experiments.registry import planned_experiments
    from gyrocompass.io.plan_files import measuring_duration_s, read_plan

    planned = read_plan(path, planned_experiments())
    if planned["protocol"] != experiment:
        raise InputError(f"--plan {path} is a plan for {planned['protocol']}; this is {experiment}")
    clash = [flag for flag, value in given.items() if value is not None]
    if clash:
        raise InputError(f"{clash[0]} and --plan both set it; give one")
    latitude = planned.get("latitude_deg")
    dwells = "dwell_s" not in experiment_class(experiment).config_type.unused  # a carousel's segment is the plan's
    out: dict[str, Any] = {"dwell": f"{planned['dwell_s']!r}s" if dwells else None,
                           "settle": f"{planned['settle_s']!r}s",
                           "positions": None if planned.get("positions") is None else int(planned["positions"]),
                           "turn_rate_deg_s": (None if planned.get("turn_rate_deg_s") is None
                                               else float(planned["turn_rate_deg_s"])),
                           "latitude_deg": float(latitude) if isinstance(latitude, (int, float)) else None,
                           "target_two_sigma_deg": None}
    stops = "target_two_sigma_deg" in {f.name for f in fields(experiment_class(experiment).config_type)}
    if stops and not at_planned_time:
        out["duration"] = f"{planned['duration_s']!r}s"
        out["target_two_sigma_deg"] = float(planned["target_two_sigma_deg"])
        return out
    expected = planned.get("expected_time_s")
    if isinstance(expected, bool) or not isinstance(expected, (int, float)) or not math.isfinite(expected):
        raise InputError(f"--plan {path}: no expected_time_s in [plan] (the plan did not reach its target)")
    out["duration"] = f"{math.ceil(measuring_duration_s(planned))}s"
    return out
