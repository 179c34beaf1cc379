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

#: readings a second (the polled part's default, 10 Hz: a hundredth of the gyro's rows), and the
#: noise of one reading, g
ACCEL_RATE_HZ = 10.0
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

    def readings_g(self, duration_s: float) -> np.ndarray:
        """The readings over the next ``duration_s`` at the shaft's angle now, ``(t_s, x, y, z)``
        per row, ``ACCEL_RATE_HZ`` apart."""
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"duration_s={duration_s} must be > 0")
        t0 = self.world.clock.now_s()
        self.world.clock.sleep(duration_s)
        n = max(1, int(duration_s * ACCEL_RATE_HZ + 1e-9))
        g = np.array(self.gravity_g(self.world.actual_angle_deg(t0)))
        rng = np.random.default_rng([self.seed, int(round(t0 * 1e6))])
        out = np.empty((n, 4))
        out[:, 0] = t0 + np.arange(1, n + 1) / ACCEL_RATE_HZ
        out[:, 1:] = g + ACCEL_NOISE_G * rng.standard_normal((n, 3))
        return out

    def mean_g(self, duration_s: float) -> tuple[float, float, float]:
        """The mean of :meth:`readings_g` over ``duration_s``."""
        x, y, z = self.readings_g(duration_s)[:, 1:].mean(axis=0)
        return float(x), float(y), float(z)

    def describe(self) -> dict:
        """Kind and noise."""
        return {"kind": "sim-accelerometer", "rate_hz": ACCEL_RATE_HZ, "noise_g": ACCEL_NOISE_G}
