"""An emulated lab: the paper's hardware (section 3) on pseudo-terminals, with the Earth turning.

A VXM controller driving a B5990TS (:mod:`.vxm`), and an SCC1300-D02 (:mod:`.scc1300`) sampled by
the microcontroller bridge (:mod:`.bridge`).  The gyro senses the Earth rate at the heading the
emulated table points to (eq. 2, with the vertical pickup of a tilted axis), plus a bias and
white noise; its accelerometer sees gravity through the same tilt.  A hardware rig file
(:meth:`EmulatedLab.rig_toml`) names the two ptys, so every command runs against the lab through
the real drivers and the real pyserial paths; the motion runs ``time_scale`` times faster than
real time, the gyro in real time.
"""

from __future__ import annotations

import math

import numpy as np

from gyrocompass.core.conventions import RAD_PER_DEG
from gyrocompass.core.earth import observable_rate_deg_s
from gyrocompass.devices.emulators.bridge import BridgeEmulator
from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator
from gyrocompass.devices.emulators.vxm import VXMEmulator

#: the B5990TS: 100 steps a degree, a positive count turns it counter-clockwise seen from above
STEPS_PER_DEG = 100.0


class EmulatedLab:
    """See the module notes.

    Parameters
    ----------
    latitude_deg, heading_of_zero_deg : float
        Where the lab is, and the true heading of the table's zero (clockwise from north).
    noise_deg_s : float
        The gyro's white noise per sample, deg/s (at least the 0.02 deg/s step, which it dithers).
    bias_deg_s : float
        The gyro's bias, deg/s.
    stage_tilt_deg, stage_tilt_azimuth_deg : float
        The table axis' tilt from vertical and the heading it leans toward.
    rate_hz : float
        The bridge's sampling rate.
    time_scale : float
        How much faster than real time the table moves.
    seed : int
        The noise's seed.
    """

    def __init__(self, *, latitude_deg: float = 61.449, heading_of_zero_deg: float = 0.0, noise_deg_s: float = 0.03,
                 bias_deg_s: float = 0.1, stage_tilt_deg: float = 0.0, stage_tilt_azimuth_deg: float = 0.0,
                 temperature_c: float = 25.0, rate_hz: float = 1000.0, time_scale: float = 20.0, seed: int = 0) -> None:
        self.latitude_deg, self.heading_of_zero_deg = latitude_deg, heading_of_zero_deg
        self.noise_deg_s, self.bias_deg_s = noise_deg_s, bias_deg_s
        self.stage_tilt_deg, self.stage_tilt_azimuth_deg = stage_tilt_deg, stage_tilt_azimuth_deg
        self.temperature_c = temperature_c
        self._rng = np.random.default_rng(seed)
        self.vxm = VXMEmulator(time_scale=time_scale, home_switch_steps=0)  # the switch at the true zero
        self.part = SCC1300Emulator(self._rate, lambda t: self.temperature_c, self._accel, powered_at_s=0.0, startup_s=0.0)
        self.bridge = BridgeEmulator(self.part, rate_hz=rate_hz)

    def stage_angle_deg(self) -> float:
        """The table's true angle, clockwise from its zero, deg."""
        return -self.vxm.position / STEPS_PER_DEG

    def heading_deg(self) -> float:
        """The sensing axis' true heading, deg."""
        return self.heading_of_zero_deg + self.stage_angle_deg()

    def _elevation_deg(self, heading_deg: float) -> float:
        return self.stage_tilt_deg * math.cos((heading_deg - self.stage_tilt_azimuth_deg) * RAD_PER_DEG)

    def _rate(self, _t: float) -> float:
        h = self.heading_deg()
        earth = float(observable_rate_deg_s(h, self.latitude_deg, elevation_deg=self._elevation_deg(h)))
        return earth + self.bias_deg_s + self.noise_deg_s * float(self._rng.standard_normal())

    def _accel(self, _t: float) -> tuple[float, float, float]:
        """Gravity in the sensor's frame (x along the sensing axis, y to its left, z up), g."""
        h = self.heading_deg()
        along = self._elevation_deg(h) * RAD_PER_DEG
        across = self.stage_tilt_deg * math.sin((h - self.stage_tilt_azimuth_deg) * RAD_PER_DEG) * RAD_PER_DEG
        noise = 0.0005 * self._rng.standard_normal(3)
        return (-math.sin(along) + noise[0], math.sin(across) + noise[1], math.cos(along) * math.cos(across) + noise[2])

    def rig_toml(self, *, sensor: str = "scc1300-d02", latitude_deg: float | None = None) -> str:
        """A hardware rig file for the lab's two ports."""
        lat = self.latitude_deg if latitude_deg is None else latitude_deg
        return (f'[rig]\nkind = "hardware"\nlatitude_deg = {lat!r}\nsensor = "{sensor}"\n\n'
                f'[stage]\ndriver = "vxm"\nport = "{self.vxm.port}"\nposition_sd_deg = 0.005\n\n'
                f'[gyro]\ndriver = "scc1300"\ntransport = "bridge"\nport = "{self.bridge.port}"\n'
                f'rate_hz = {self.bridge.rate_hz!r}\n')

    def close(self) -> None:
        """Stop both devices."""
        self.bridge.close()
        self.vxm.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
