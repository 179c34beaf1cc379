"""Rig files: TOML that says what a rig is made of, one table per part.

A simulated rig's file has ``[rig]`` (``kind = "sim"``, ``seed``, ``sensor``, ``latitude_deg``),
``[truth]``, ``[stage]`` and ``[environment]``, every key checked
(:class:`~gyrocompass.devices.sim.sim_rig.SimRigFile`).  Errors are one line naming the file.  This
module reads the file and knows nothing of devices: which kinds have a driver is the rig
registry's to say (``gyrocompass.devices.rig_kinds``), asked by the caller.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from gyrocompass.core.errors import InputError
from gyrocompass.io.input_files import check_small_file


def read_rig_file(path: str, *, kinds: tuple[str, ...], label: str = "--rig") -> tuple[str, dict[str, Any]]:
    """The rig kind and the tables of a rig file (``label`` names it in the messages: the flag
    or the argument the user typed; ``kinds`` are those the caller has drivers for).

    Raises
    ------
    InputError
        For a missing, unreadable or invalid file, or an unknown kind.
    """
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{label} {path}: is a directory, not a rig file (use 'sim' or a rig TOML file)")
    if not p.exists():
        raise InputError(f"{label} {path}: no such file (use 'sim' or a rig TOML file)")
    check_small_file(p, f"{label} {path}")
    try:
        tables = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError) as exc:
        raise InputError(f"{label} {path}: not a readable TOML file ({str(exc).splitlines()[0]})") from None
    for name, table in tables.items():
        if not isinstance(table, dict):
            raise InputError(f"{label} {path}: {name} = ... lies outside a table; every key belongs in [rig], [truth], ...")
    if "kind" not in tables.get("rig", {}):
        # never a default: a hardware file that lost its contents would record hours of simulation
        raise InputError(f"{label} {path}: [rig] kind is missing; say what the rig is: kind = \"sim\" or "
                         f"kind = \"hardware\" in a [rig] table (kinds: {', '.join(kinds)})")
    kind = tables["rig"]["kind"]
    if not isinstance(kind, str) or kind not in kinds:
        raise InputError(f"{label} {path}: [rig] kind={kind!r} has no driver in this version; kinds: {', '.join(kinds)}")
    return kind, tables
