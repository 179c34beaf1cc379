"""Range checks for the fields of specifications (sensors, stages, environments).

Every failure is one line naming the owner, the field, its value with its unit and the allowed
range: ``sensor 'x': arw_deg_rth=-1 deg/sqrt(h) is outside [0, 100]``.
"""

from __future__ import annotations

import math
import dataclasses
import difflib
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Limit:
    """Allowed range of one field, closed unless ``lo_open``."""

    lo: float
    hi: float
    unit: str
    lo_open: bool = False


def check_field(name: str, value, limit: Limit, owner: str) -> float:
    """The value as a float, or ValueError with the one-line message."""
    if isinstance(value, bool) or isinstance(value, str):
        raise ValueError(f"{owner}: {name}={value!r} is not a number ({limit.unit})")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        shown = repr(value) if len(repr(value)) < 40 else repr(value)[:37] + "..."
        raise ValueError(f"{owner}: {name}={shown} is not a number ({limit.unit})") from None
    bad = not math.isfinite(v) or v > limit.hi or v < limit.lo or (limit.lo_open and v == limit.lo)
    if bad:
        lo_br = "(" if limit.lo_open else "["
        raise ValueError(f"{owner}: {name}={value} {limit.unit} is outside {lo_br}{limit.lo:g}, {limit.hi:g}]")
    return v


def check_fields(spec, limits: dict[str, Limit], owner: str) -> None:
    """Check (and store as floats) the listed fields of a frozen dataclass, in place."""
    for name, limit in limits.items():
        object.__setattr__(spec, name, check_field(name, getattr(spec, name), limit, owner))


def _type_error(owner: str, key: str, value: Any, wanted: str) -> ValueError:
    shown = repr(value) if len(repr(value)) < 40 else repr(value)[:37] + "..."
    return ValueError(f"{owner}: {key}={shown} must be {wanted}")


def check_table(table: dict, cls: type, owner: str, *, exclude: tuple[str, ...] = (), word: str = "key") -> dict[str, Any]:
    """Keyword arguments for the dataclass ``cls`` from a table of a user's file (TOML), checked.

    Every key must be a field of ``cls`` (a near miss is named: ``sede`` -> ``seed``), and every
    value of the field's type: numbers for ``float`` fields (booleans and strings are not
    numbers), whole numbers for ``int`` fields, strings for ``str``, lists of strings for
    ``tuple[str, ...]``.  Ranges are the dataclass's own checks, which run when it is built.

    Parameters
    ----------
    table : dict
        The table as parsed.
    cls : type
        A dataclass whose field annotations are ``float``, ``int``, ``str``, ``bool`` or
        ``tuple[str, ...]``.
    owner : str
        Where the table comes from, for the messages (``rig.toml [stage]``).
    exclude : tuple of str
        Fields that may not be given in this table.
    word : str
        What the messages call an entry (``key``, ``field``).

    Raises
    ------
    ValueError
        One line naming the owner, the key and what is wrong.
    """
    if not isinstance(table, dict):
        raise ValueError(f"{owner} must be a table of keys")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and f.name not in exclude}
    out: dict[str, Any] = {}
    for key, value in table.items():
        if key not in fields:
            near = difflib.get_close_matches(key, list(fields), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else f"; {word}s: {', '.join(sorted(fields))}"
            raise ValueError(f"{owner}: unknown {word} {key!r}{hint}")
        kind = str(fields[key].type).replace(" ", "")
        if kind in ("float", "float|None"):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise _type_error(owner, key, value, "a number")
        elif kind in ("int", "int|None"):
            if isinstance(value, bool) or not isinstance(value, int):
                raise _type_error(owner, key, value, "a whole number")
        elif kind in ("str", "str|None"):
            if not isinstance(value, str):
                raise _type_error(owner, key, value, "a string")
        elif kind == "bool":
            if not isinstance(value, bool):
                raise _type_error(owner, key, value, "true or false")
        elif kind == "tuple[str,...]":
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise _type_error(owner, key, value, "a list of strings")
            value = tuple(value)
        else:
            raise _type_error(owner, key, value, "set elsewhere, not in this file")
        out[key] = value
    return out
