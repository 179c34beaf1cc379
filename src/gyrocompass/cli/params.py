"""Parsing values with units at the command line: durations and latitudes; the names of the
registered experiments and estimators."""

from __future__ import annotations

import math
import re
from typing import Any

import click

from gyrocompass.core.conventions import MAX_ANGLE_DEG
from gyrocompass.core.physics.earth import check_latitude_deg
from gyrocompass.core.errors import InputError

_DURATION = re.compile(r"^\s*([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(s|sec|min|m|h|hr|d)?\s*$")
_FACTORS = {None: 1.0, "s": 1.0, "sec": 1.0, "min": 60.0, "m": 60.0, "h": 3600.0, "hr": 3600.0, "d": 86400.0}


#: the longest duration any flag takes, s (a year: an Allan record of weeks fits, 1e9 h does not)
MAX_DURATION_S = 366 * 86400.0


def parse_duration_s(text: str, name: str = "--duration", *, allow_zero: bool = False) -> float:
    """``90s``, ``5min``, ``8h``, ``1.5d`` or plain seconds, to seconds (> 0, or >= 0 with
    ``allow_zero`` for waits such as a settling or dead time).

    Raises
    ------
    InputError
        One line naming the flag ``name``.
    """
    match = _DURATION.match(str(text))
    if not match:
        raise InputError(f"{name} {text!r} is not a duration; use e.g. 90s, 5min, 8h")
    value = float(match.group(1)) * _FACTORS[match.group(2)]
    if math.isinf(value):  # 1e400s: a number too large for a float, not one below zero
        raise InputError(f"{name} {text!r} is longer than a year ({MAX_DURATION_S / 86400:g} d), the longest "
                         "experiment this tool plans or simulates")
    if not (math.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
        raise InputError(f"{name} {text!r} must be {'>= 0' if allow_zero else '> 0'}")
    if value > MAX_DURATION_S:
        raise InputError(f"{name} {text!r} is longer than a year ({MAX_DURATION_S / 86400:g} d), the longest "
                         "experiment this tool plans or simulates")
    return value


def check_latitude(latitude_deg: float, name: str = "--latitude") -> float:
    """The latitude given with flag ``name``, checked by the Earth model (one line naming the flag).

    Warnings (a near-polar latitude) pass through.
    """
    try:
        return check_latitude_deg(latitude_deg)
    except ValueError as exc:
        text = str(exc)
        raise InputError(f"{name} {text.split('=', 1)[1] if text.startswith('latitude_deg=') else text}") from None


#: The figure formats the plotting commands write, by file extension.
PLOT_FORMATS = (".png", ".pdf", ".svg")


def check_plot_path(path: str | None, name: str = "--plot") -> str | None:
    """Refuse, before any work, a plot file whose extension names no format we write."""
    if path is None:
        return None
    ext = "." + path.rsplit(".", 1)[-1].lower() if "." in path.rsplit("/", 1)[-1] else ""
    if ext not in PLOT_FORMATS:
        raise InputError(f"{name} {path}: name the file .png, .pdf or .svg (the format follows the extension)")
    return path


class ExperimentName(click.ParamType):
    """A registered experiment's name (the registry is read when the command runs, not at start-up).

    Parameters
    ----------
    scored : bool
        Only experiments whose result estimates a quantity (that a campaign can score).
    predicted : bool
        Only experiments a prediction models.
    """

    name = "experiment"

    def __init__(self, *, scored: bool = False, predicted: bool = False) -> None:
        self.scored, self.predicted = scored, predicted

    def names(self) -> list[str]:
        """The names this parameter takes."""
        from gyrocompass.experiments.registry import EXPERIMENTS

        return [n for n, cls in EXPERIMENTS.items() if (not self.scored or cls.quantity is not None)
                and (not self.predicted or cls.prediction_schedule is not None)]

    def convert(self, value: Any, param: Any, ctx: Any) -> str:
        """The name, if registered."""
        names = self.names()
        if value not in names:
            self.fail(f"{value!r} is not one of {', '.join(names)}", param, ctx)
        return str(value)

    def get_metavar(self, param: Any, ctx: Any = None) -> str:
        """What the help shows."""
        return "{" + ",".join(self.names()) + "}"


class EstimatorName(click.ParamType):
    """A registered estimator's name, looked up when the command runs (so a registered plugin counts)."""

    name = "estimator"

    def convert(self, value: Any, param: Any, ctx: Any) -> str:
        """The name, if registered."""
        from gyrocompass.core.estimation.estimator_registry import ESTIMATORS

        if value not in ESTIMATORS:
            self.fail(f"{value!r} is not one of {', '.join(ESTIMATORS)}", param, ctx)
        return str(value)

    def get_metavar(self, param: Any, ctx: Any = None) -> str:
        """What the help shows."""
        from gyrocompass.core.estimation.estimator_registry import ESTIMATORS

        return "[" + "|".join(ESTIMATORS) + "]"


def carousel_options(command):
    """The carousel's flags (``--turn-rate``, ``--segment``, ``--travel``), as ``run`` and
    ``montecarlo`` take them."""
    for option in reversed([
        click.option("--turn-rate", "turn_rate_deg_s", type=float, default=None,
                     help="Carousel: the stage's constant turning rate, deg/s (default 1)."),
        click.option("--segment", "segment_deg", type=float, default=None,
                     help="Carousel: the turn each mean is taken over, deg (default 45)."),
        click.option("--travel", "travel_deg", type=float, default=None,
                     help="Carousel: turn this far, then back (the cable's travel), deg; 0 turns one way (default 360)."),
    ]):
        command = option(command)
    return command


def check_finite_deg(value: float | None, flag: str) -> None:
    """Refuse a NaN, infinite or absurdly large angle given on the command line
    (:data:`~gyrocompass.core.conventions.MAX_ANGLE_DEG`)."""
    if value is not None and not math.isfinite(value):
        raise InputError(f"{flag} {value} must be a finite angle (deg)")
    if value is not None and abs(value) > MAX_ANGLE_DEG:
        raise InputError(f"{flag} {value:g} must lie within +-{MAX_ANGLE_DEG:g} deg (an angle: 400 is 40)")
