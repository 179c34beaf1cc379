"""Sensor files: the shipped presets and users' own TOML files, validated field by field.

A sensor file is TOML with the fields of :class:`~gyrocompass.core.physics.gyro_model.GyroSpec`; units are
in the field names.  Unknown fields, wrong types and out-of-range values are errors that name the
file, the field, its unit and the allowed range.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from gyrocompass.core.physics.gyro_model import GyroSpec
from gyrocompass.core.support.validation import check_table
from gyrocompass.core.errors import InputError
from gyrocompass.io.input_files import check_small_file

def _preset_dir():
    return resources.files("gyrocompass") / "data" / "sensors"


def preset_names() -> list[str]:
    """The names of the shipped sensor presets."""
    return sorted(p.name[:-5] for p in _preset_dir().iterdir() if p.name.endswith(".toml"))


def _parse(text: str, origin: str) -> GyroSpec:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{origin}: not valid TOML ({exc})") from None
    for required in ("name", "arw_deg_rth", "bias_instability_deg_h"):
        if required not in data:
            raise InputError(f"{origin}: field {required!r} is missing")
    try:
        data = check_table(data, GyroSpec, origin, word="field")
    except ValueError as exc:
        raise InputError(str(exc)) from None
    try:
        return GyroSpec(**data)
    except ValueError as exc:
        raise InputError(f"{origin}: {exc}") from None


def load_sensor(name_or_path: str) -> GyroSpec:
    """A preset by name (``scc1300-d02``) or a sensor file by path."""
    if name_or_path in preset_names():
        res = _preset_dir() / f"{name_or_path}.toml"
        return _parse(res.read_text(encoding="utf-8"), f"preset {name_or_path}")
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.exists():
            raise InputError(f"{p}: no such sensor file")
        check_small_file(p, str(p))
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{p}: cannot be read ({exc})") from None
        return _parse(text, str(p))
    raise InputError(f"sensor {name_or_path!r} is neither a preset ({', '.join(preset_names())}) nor a file")


def preset_text(name: str) -> str:
    """A preset's TOML text, with its sources and assumptions."""
    if name not in preset_names():
        raise InputError(f"sensor {name!r} is not a preset; presets: {', '.join(preset_names())}")
    return (_preset_dir() / f"{name}.toml").read_text(encoding="utf-8")
