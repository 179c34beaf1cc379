"""The simulated rig's accelerometer: gravity seen through the stage's tilt at the shaft's true
angle (the same tilt the simulated gyro's sensing axis follows), with white noise.

Each reading's noise comes from a generator seeded by the rig's seed and the reading's time, so
the accelerometer keeps no state and does not disturb the gyro's random streams or checkpoints.
"""

from __future__ import annotations

import math

import numpy as np

from gyrocompass.core.conventions import RAD_PER_DEG
from gyrocompass.devices.sim.world import SimWorld

#: readings a second, and the noise of one reading, g
ACCEL_RATE_HZ = 100.0
ACCEL_NOISE_G = 0.001


class SimAccelerometer:
    """:class:`~gyrocompass.devices.interfaces.Accelerometer` of a simulated rig."""

    def __init__(self, world: SimWorld, seed: int) -> None:
        self.world, self.seed = world, int(seed)

    def gravity_g(self, stage_angle_deg: float) -> tuple[float, float, float]:
        """The noiseless reading at a shaft angle, g."""
        tr = self.world.truth
        h = tr.heading_of_zero_deg + stage_angle_deg
        along = self.world.elevation_deg(float(stage_angle_deg)) * RAD_PER_DEG
        across = tr.stage_tilt_deg * math.sin((h - tr.stage_tilt_azimuth_deg) * RAD_PER_DEG) * RAD_PER_DEG
        return -math.sin(along), math.sin(across), math.cos(along) * math.cos(across)

    def mean_g(self, duration_s: float) -> tuple[float, float, float]:
        """Average over ``duration_s`` at the shaft's angle now."""
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"duration_s={duration_s} must be > 0")
        t0 = self.world.clock.now_s()
        self.world.clock.sleep(duration_s)
        n = max(1, int(duration_s * ACCEL_RATE_HZ))
        g = np.array(self.gravity_g(self.world.actual_angle_deg(t0)))
        rng = np.random.default_rng([self.seed, int(round(t0 * 1e6))])
        return tuple(float(x) for x in g + ACCEL_NOISE_G * rng.standard_normal(3) / math.sqrt(n))  # type: ignore[return-value]

    def describe(self) -> dict:
        """Kind and noise."""
        return {"kind": "sim-accelerometer", "rate_hz": ACCEL_RATE_HZ, "noise_g": ACCEL_NOISE_G}
