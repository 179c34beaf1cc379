"""Rig kinds by name: how a session header's rig configuration becomes a working rig.

A rig kind turns the plain JSON of a configuration (what a session header keeps) into a typed
configuration and builds the rig from it.  Everything above the devices asks this registry and
never which kind a rig is; a new kind of hardware is one entry here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from gyrocompass.devices.hardware.hardware_rig import HardwareRig, HardwareRigConfig
from gyrocompass.devices.interfaces import Rig
from gyrocompass.devices.sim.sim_rig import SimRig, SimRigConfig
from gyrocompass.devices.sim.world import Truth


class RigConfig(Protocol):
    """What every rig configuration offers the layers above."""

    kind: str

    @property
    def latitude_deg(self) -> float:
        """The lab's latitude, deg."""
        ...

    @property
    def stage_position_sd_deg(self) -> float:
        """The stage's random positioning error per move, deg, as the rig states it."""
        ...

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON values, ``kind`` included."""
        ...


@dataclass(frozen=True)
class RigKind:
    """One kind of rig.

    Attributes
    ----------
    name : str
        The ``kind`` of its configurations.
    config_from_dict : callable
        A header's configuration to the typed one (ValueError when malformed).
    build : callable
        The typed configuration to a rig (DeviceError when the devices cannot be opened).
    truth : callable
        The truth a configuration holds (simulated rigs), or None.
    simulated : bool
        Its rigs simulate the physics (they take a seed and a true heading, their sessions can
        be scored, and they run as fast as they compute or paced, ``rig.pace(time_scale)``);
        False: real devices, driven by hand too (``gyrocompass stage``).
    """

    name: str
    config_from_dict: Callable[[dict[str, Any]], Any]
    build: Callable[[Any], Rig]
    truth: Callable[[Any], Truth | None]
    simulated: bool


RIG_KINDS: dict[str, RigKind] = {
    "sim": RigKind("sim", SimRigConfig.from_dict, SimRig, lambda config: config.truth, True),
    "hardware": RigKind("hardware", HardwareRigConfig.from_dict, HardwareRig, lambda config: None, False),
}


def register_rig_kind(kind: RigKind) -> None:
    """Add a rig kind (ValueError if its name is taken by another)."""
    if RIG_KINDS.get(kind.name, kind) is not kind:
        raise ValueError(f"rig kind {kind.name!r} is registered already")
    RIG_KINDS[kind.name] = kind


def rig_kind(name: str) -> RigKind:
    """The kind by name; ValueError naming the known kinds."""
    try:
        return RIG_KINDS[name]
    except KeyError:
        raise ValueError(f"rig kind {name!r} is unknown; kinds: {', '.join(RIG_KINDS)}") from None


def rig_config_from_dict(d: dict[str, Any]) -> RigConfig:
    """The typed configuration of a header's ``rig`` entry; ValueError when malformed."""
    if not isinstance(d, dict):
        raise ValueError("the rig configuration is not a table")
    return rig_kind(str(d.get("kind"))).config_from_dict(d)


def build_rig(config: RigConfig, *, time_scale: float | None = None) -> Rig:
    """Build the rig a configuration describes; a simulated one paced at ``time_scale`` times
    real time where given (ValueError for a real rig: it runs in real time)."""
    kind = rig_kind(config.kind)
    if time_scale is not None and not kind.simulated:
        raise ValueError("a time scale is a simulation's: real devices run in real time")
    rig = kind.build(config)
    if time_scale is not None:
        rig.pace(time_scale)  # type: ignore[attr-defined]  # every simulated kind's rig paces
    return rig


def rig_true_heading_deg(config: RigConfig) -> float | None:
    """The stage zero's true heading, deg, of a simulated rig's configuration; None for real hardware."""
    truth = rig_truth(config)
    return None if truth is None else float(truth.heading_of_zero_deg)


def rig_truth(config: RigConfig) -> Truth | None:
    """The truth of a simulated rig's configuration, None for real hardware."""
    return rig_kind(config.kind).truth(config)
