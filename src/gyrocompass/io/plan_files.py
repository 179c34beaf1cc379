"""Plan files: the schedule ``gyrocompass plan --out`` picked, as ``run --plan`` and
``montecarlo --plan`` read it.

One ``[plan]`` table of plain values: ``protocol`` (the experiment that runs it), ``positions``
(indexing), ``dwell_s``, ``settle_s``, ``duration_s`` (the budget), ``target_two_sigma_deg``,
``expected_time_s`` (when the bound reaches the target), ``sensor`` and ``latitude_deg`` (what it
was planned for).
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Collection
from pathlib import Path
from typing import Any

from gyrocompass.core.errors import InputError
from gyrocompass.io.input_files import check_small_file

#: The keys of a plan file's [plan] table.
PLAN_KEYS = ("protocol", "positions", "turn_rate_deg_s", "dwell_s", "settle_s", "duration_s", "target_two_sigma_deg", "expected_time_s",
             "sensor", "latitude_deg")


def write_plan(path: str | Path, plan: dict[str, Any], comments: list[str]) -> None:
    """Write ``plan`` (the keys of :data:`PLAN_KEYS`; None left out) under its comment lines."""
    lines = [f"# {c}" for c in comments] + ["[plan]"]
    lines += [f"{key} = {json.dumps(plan[key])}" for key in PLAN_KEYS if plan.get(key) is not None]
    Path(path).write_text("\n".join(lines) + "\n")


def read_plan(path: str, protocols: Collection[str]) -> dict[str, Any]:
    """A plan file's [plan] table, checked, its ``protocol`` one of ``protocols`` (InputError in
    one line)."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"--plan {path}: no such file")
    check_small_file(p, f"--plan {path}")
    try:
        table = tomllib.loads(p.read_text(encoding="utf-8")).get("plan")
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"--plan {path}: not a TOML file ({str(exc).splitlines()[0]})") from None
    if not isinstance(table, dict):
        raise InputError(f"--plan {path}: no [plan] table (write one with gyrocompass plan --out)")
    unknown = sorted(set(table) - set(PLAN_KEYS))
    if unknown:
        raise InputError(f"--plan {path}: unknown key {unknown[0]!r} in [plan]")
    for key in ("dwell_s", "settle_s", "duration_s", "target_two_sigma_deg"):
        v = table.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise InputError(f"--plan {path}: [plan] {key} = {v!r} must be a finite number >= 0")
    if table.get("protocol") not in protocols:
        raise InputError(f"--plan {path}: [plan] protocol = {table.get('protocol')!r}; a plan runs {' or '.join(protocols)}")
    return table


def measuring_duration_s(plan: dict[str, Any]) -> float:
    """The budget that measures a plan at its planned time (``expected_time_s``): that time and
    half a pair's slack (its dwell and settle).  A run's budget is one it ends within, judged by
    the pair just done, so a budget of the planned time alone would leave out the pair ending at
    it whenever a real pair is a little longer than the planner's."""
    return float(plan["expected_time_s"]) + float(plan["dwell_s"]) + float(plan["settle_s"])

