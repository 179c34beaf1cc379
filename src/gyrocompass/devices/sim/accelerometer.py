"""The simulated rig's accelerometer: the specific force (the reaction to gravity, +1 g up at rest)
along the rig's axes at the shaft's true angle, through the same tilt the simulated gyro's
sensing axis follows (:meth:`~gyrocompass.devices.sim.world.SimWorld.specific_force_g`), with
white noise.  Its axes are the rig's own (x along the sensing axis, y to its left, z up), as a
real part's are once the rig file's mapping has turned them.

Each reading's noise comes from a generator seeded by the rig's seed and the reading's time, so
the accelerometer keeps no state and does not disturb the gyro's random streams or checkpoints.
"""

from __future__ import annotations

import math

import numpy as np

from gyrocompass.devices.sim.world import SimWorld

#: readings a second (the polled part's default, 10 Hz: a hundredth of the gyro's rows), and the
#: noise of one reading, g
ACCEL_RATE_HZ = 10.0
ACCEL_NOISE_G = 0.001


class SimAccelerometer:
    """:class:`~gyrocompass.devices.interfaces.Accelerometer` of a simulated rig."""

    def __init__(self, world: SimWorld, seed: int) -> None:
        self.world, self.seed = world, int(seed)

    def specific_force_g(self, stage_angle_deg: float) -> tuple[float, float, float]:
        """The noiseless reading at a shaft angle, g."""
        return self.world.specific_force_g(float(stage_angle_deg))

    def readings_g(self, duration_s: float) -> np.ndarray:
        """The readings over the next ``duration_s`` at the shaft's angle now, ``(t_s, x, y, z)``
        per row, ``ACCEL_RATE_HZ`` apart."""
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"duration_s={duration_s} must be > 0")
        t0 = self.world.clock.now_s()
        self.world.clock.sleep(duration_s)
        n = max(1, int(duration_s * ACCEL_RATE_HZ + 1e-9))
        g = np.array(self.specific_force_g(self.world.actual_angle_deg(t0)))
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
