"""The experiments by name: what ``run``, ``predict``, ``replay`` and ``report`` offer and dispatch on."""

from __future__ import annotations

from typing import Any

from gyrocompass.experiments.base import Experiment
from gyrocompass.experiments.characterize import Characterize
from gyrocompass.experiments.earth_rate import EarthRate
from gyrocompass.experiments.seek import Seek
from gyrocompass.experiments.sweep import Sweep

EXPERIMENTS: dict[str, type[Experiment[Any, Any]]] = {cls.name: cls for cls in (EarthRate, Sweep, Seek, Characterize)}


def experiment_class(name: str) -> type[Experiment[Any, Any]]:
    """The experiment class by name; ValueError naming the known ones."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise ValueError(f"experiment {name!r} is unknown; use {', '.join(EXPERIMENTS)}") from None


def make_experiment(name: str, config_dict: dict[str, Any]) -> Experiment[Any, Any]:
    """The experiment of a session header (its name and its configuration's plain values)."""
    cls = experiment_class(name)
    return cls(cls.config_type.from_dict(config_dict))
