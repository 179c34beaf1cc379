"""A simulated rig: clock, gyro (with its thermometer) and stage over one shared world.

Its configuration (:class:`SimRigConfig`) is everything that fixes a simulated run: the sensor
as simulated, the truth, the stage, the thermal environment and the seed.  Its state
(:meth:`SimRig.state_dict`) is everything that changes: the clock, every random generator, the
filter and noise states of the gyro, the stage's angles and the motion history, as plain JSON
values, so a checkpoint restores it exactly without pickling any code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from gyrocompass.core.physics.disturbances import SpikeSpec
from gyrocompass.core.physics.gyro_model import EnvironmentSpec, GyroSpec
from gyrocompass.devices.sim.accelerometer import SimAccelerometer
from gyrocompass.devices.sim.gyro import SimGyro
from gyrocompass.devices.sim.stage import SimStage, StageSpec
from gyrocompass.devices.sim.world import SimClock, SimWorld, Truth


@dataclass(frozen=True)
class SimRigConfig:
    """What a simulated rig is made of (see the module notes).

    Attributes
    ----------
    sensor : GyroSpec
        The gyro as simulated (the truth; an experiment may be told another spec).
    truth : Truth
        Latitude, heading of the stage zero, tilts.
    seed : int
        Seed of every random draw of gyro and stage (>= 0).
    stage : StageSpec
        The simulated stage.
    environment : EnvironmentSpec
        The thermal environment.
    spikes : SpikeSpec
        Rate spikes of a lab (a door, a knock; :mod:`~gyrocompass.core.physics.disturbances`),
        none by default.
    """

    kind: ClassVar[str] = "sim"

    sensor: GyroSpec
    truth: Truth
    seed: int = 0
    stage: StageSpec = field(default_factory=StageSpec)
    environment: EnvironmentSpec = field(default_factory=EnvironmentSpec)
    spikes: SpikeSpec = field(default_factory=SpikeSpec)

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed={self.seed!r} must be a whole number >= 0")

    @property
    def latitude_deg(self) -> float:
        """The latitude of the simulated lab, deg."""
        return self.truth.latitude_deg

    @property
    def stage_position_sd_deg(self) -> float:
        """The stage's random positioning error per move, deg (for the filter's Q)."""
        return self.stage.stage_position_sd_deg

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON values (the session header keeps them)."""
        out = {"kind": self.kind, "seed": self.seed, "sensor": self.sensor.as_dict(), "truth": self.truth.as_dict(),
               "stage": self.stage.as_dict(), "environment": self.environment.as_dict()}
        if self.spikes.on:  # a quiet lab's header is as it was before spikes existed
            out["spikes"] = self.spikes.as_dict()
        return out

    @staticmethod
    def from_dict(d: dict[str, Any]) -> SimRigConfig:
        """The config that :meth:`as_dict` wrote; ValueError when malformed."""
        try:
            if d.get("kind") != "sim":
                raise ValueError(f"kind {d.get('kind')!r} is not 'sim'")
            return SimRigConfig(sensor=GyroSpec.from_dict(d["sensor"]), truth=Truth(**d["truth"]), seed=d["seed"],
                                stage=StageSpec(**d["stage"]), environment=EnvironmentSpec(**d["environment"]),
                                spikes=SpikeSpec(**d.get("spikes", {})))
        except (KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"simulated rig: malformed configuration ({exc})") from None


class SimRig:
    """The :class:`~gyrocompass.devices.interfaces.Rig` of a simulation; ``truth`` is for scoring only."""

    def __init__(self, config: SimRigConfig) -> None:
        self.config = config
        g_seed, s_seed = np.random.SeedSequence(config.seed).spawn(2)
        self.world = SimWorld(config.truth, config.environment, SimClock(), spikes=config.spikes, seed=config.seed)
        self.clock = self.world.clock
        self.gyro = SimGyro(config.sensor, self.world, g_seed)
        self.stage = SimStage(config.stage, self.world, s_seed)
        self.accelerometer = SimAccelerometer(self.world, config.seed)

    @property
    def truth(self) -> Truth:
        """What the simulation knows and an experiment must estimate."""
        return self.world.truth

    def describe(self) -> dict[str, Any]:
        """Kind, devices, truth and environment."""
        return {"kind": "sim", "gyro": self.gyro.describe(), "stage": self.stage.describe(),
                "truth": self.truth.as_dict(), "environment": self.world.environment.as_dict()}

    def state_dict(self) -> dict[str, Any]:
        """World (clock, motion), gyro and stage states."""
        return {"kind": "sim", "world": self.world.state_dict(), "gyro": self.gyro.state_dict(),
                "stage": self.stage.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue exactly from :meth:`state_dict`; ValueError when malformed."""
        if not isinstance(state, dict) or state.get("kind") != "sim":
            raise ValueError("the saved rig state is not a simulated rig's")
        try:
            world, gyro, stage = state["world"], state["gyro"], state["stage"]
        except KeyError as exc:
            raise ValueError(f"simulated rig: malformed state (no {exc})") from None
        self.world.load_state_dict(world)
        self.gyro.load_state_dict(gyro)
        self.stage.load_state_dict(stage)

    def pace(self, time_scale: float | None) -> None:
        """Run at most ``time_scale`` times faster than real time (see :meth:`SimClock.pace`)."""
        self.clock.pace(time_scale)

    def prepare(self, *, timeout_s: float = 600.0) -> None:
        """Nothing to do: the simulated stage starts at its zero."""

    def reacquire(self, last_angle_deg: float, *, timeout_s: float = 600.0) -> None:
        """Nothing to do: the restored state is exact."""

    def close(self) -> None:
        """Close the devices."""
        self.gyro.close()
        self.stage.close()


def make_sim_rig(spec: GyroSpec, truth: Truth, *, seed: int, stage: StageSpec | None = None,
                 environment: EnvironmentSpec | None = None) -> SimRig:
    """A simulated rig from its parts; ``seed`` fixes every random draw of gyro and stage."""
    return SimRig(SimRigConfig(sensor=spec, truth=truth, seed=seed, stage=stage or StageSpec(),
                               environment=environment or EnvironmentSpec()))


#: Tables of a simulated rig's file.
SIM_RIG_TABLES = ("rig", "truth", "stage", "environment", "spikes")


@dataclass(frozen=True)
class RigTable:
    """The ``[rig]`` table of a simulated rig's file."""

    kind: str = "sim"
    seed: int = 0
    sensor: str = "scc1300-d02"
    latitude_deg: float = 61.449


@dataclass(frozen=True)
class SimRigFile:
    """A simulated rig's file, every table checked (:func:`~gyrocompass.core.support.validation.check_table`)."""

    rig: RigTable
    truth: dict[str, Any]
    stage: StageSpec
    environment: EnvironmentSpec
    origin: str
    spikes: SpikeSpec = field(default_factory=SpikeSpec)

    @staticmethod
    def from_tables(tables: dict[str, Any], origin: str) -> SimRigFile:
        """Check the file's tables: unknown tables and keys, types, ranges, conflicts.

        Raises
        ------
        ValueError
            One line naming the file, the table, the key and what is wrong.
        """
        from gyrocompass.core.support.validation import check_table

        unknown = sorted(set(tables) - set(SIM_RIG_TABLES))
        if unknown:
            raise ValueError(f"{origin}: unknown table [{unknown[0]}]; a simulated rig has {', '.join(SIM_RIG_TABLES)}")
        rig = RigTable(**check_table(tables.get("rig", {}), RigTable, f"{origin} [rig]"))
        if rig.seed < 0:
            raise ValueError(f"{origin} [rig]: seed={rig.seed} must be >= 0")
        truth = check_table(tables.get("truth", {}), Truth, f"{origin} [truth]")
        if "latitude_deg" in truth and "latitude_deg" in tables.get("rig", {}) and truth["latitude_deg"] != rig.latitude_deg:
            raise ValueError(f"{origin}: [rig] latitude_deg={rig.latitude_deg} and [truth] latitude_deg="
                             f"{truth['latitude_deg']} disagree; give it once")
        try:
            stage = StageSpec(**check_table(tables.get("stage", {}), StageSpec, f"{origin} [stage]"))
            env = EnvironmentSpec(**check_table(tables.get("environment", {}), EnvironmentSpec, f"{origin} [environment]"))
            spikes = SpikeSpec(**check_table(tables.get("spikes", {}), SpikeSpec, f"{origin} [spikes]"))
            Truth(**{"latitude_deg": rig.latitude_deg, "heading_of_zero_deg": 0.0, **truth})
        except ValueError as exc:
            raise ValueError(f"{origin}: {exc}") from None
        return SimRigFile(rig, truth, stage, env, origin, spikes)

    def config(self, sensor: GyroSpec, *, seed: int | None = None, latitude_deg: float | None = None,
               heading_of_zero_deg: float | None = None, default_heading_of_zero_deg: float = 0.0) -> SimRigConfig:
        """The rig's configuration, with the command line's explicit choices over the file's, and
        ``default_heading_of_zero_deg`` where neither gives the true heading."""
        truth = dict(self.truth)
        if latitude_deg is not None:
            truth["latitude_deg"] = latitude_deg
        truth.setdefault("latitude_deg", self.rig.latitude_deg)
        if heading_of_zero_deg is not None:
            truth["heading_of_zero_deg"] = heading_of_zero_deg
        truth.setdefault("heading_of_zero_deg", default_heading_of_zero_deg)
        return SimRigConfig(sensor=sensor, truth=Truth(**truth), seed=self.rig.seed if seed is None else seed,
                            stage=self.stage, environment=self.environment, spikes=self.spikes)
