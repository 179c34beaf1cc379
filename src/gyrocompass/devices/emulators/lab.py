"""An emulated lab: the paper's hardware (section 3) on pseudo-terminals, with the Earth turning.

A VXM controller driving a B5990TS (:mod:`.vxm`), and an SCC1300-D02 (:mod:`.scc1300`) sampled by
the microcontroller bridge (:mod:`.bridge`).  The lab's physics is vector algebra of its own, in a
local east-north-up frame, sharing nothing with the simulator: the plate's frame at the table's
true angle (x along the gyro's sensing axis, y to its left, z up) is turned by the tilt of the
table's axis (a rotation matrix about the horizontal axis that leans the vertical toward
``stage_tilt_azimuth_deg``); the gyro senses the Earth-rate vector along its x, plus a bias and
white noise; the accelerometer reads the specific force (+1 g up) along the part's own axes,
which sit on the plate as ``accel_along`` / ``accel_up`` say (so a lab can mount the part turned,
and its rig file must then say so).  A hardware rig file (:meth:`EmulatedLab.rig_toml`) names
the two ptys, so every command runs against the lab through the real drivers and the real
pyserial paths; the motion runs ``time_scale`` times faster than real time, the gyro in real time,
each sample taken at the table's angle at its own time (the bridge's thread may run late).
"""

from __future__ import annotations

import math

import numpy as np

from gyrocompass.devices.emulators.bridge import BridgeEmulator
from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator
from gyrocompass.devices.emulators.vxm import VXMEmulator

#: the Earth's rotation rate, deg/s (WGS84's 7.292115e-5 rad/s), the lab's own
EARTH_RATE_DEG_S = math.degrees(7.292115e-5)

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
        The table axis' tilt from vertical and the heading its top leans toward.
    rate_hz : float
        The bridge's sampling rate.
    time_scale : float
        How much faster than real time the table moves.
    seed : int
        The noise's seed.
    accel_along, accel_up : str
        The part's accelerometer axis (with sign) along the sensing axis, and the one pointing up.
    """

    def __init__(self, *, latitude_deg: float = 61.449, heading_of_zero_deg: float = 0.0, noise_deg_s: float = 0.03,
                 bias_deg_s: float = 0.1, stage_tilt_deg: float = 0.0, stage_tilt_azimuth_deg: float = 0.0,
                 temperature_c: float = 25.0, rate_hz: float = 1000.0, time_scale: float = 20.0, seed: int = 0,
                 accel_along: str = "+x", accel_up: str = "+z") -> None:
        self.latitude_deg, self.heading_of_zero_deg = latitude_deg, heading_of_zero_deg
        self.noise_deg_s, self.bias_deg_s = noise_deg_s, bias_deg_s
        self.stage_tilt_deg, self.stage_tilt_azimuth_deg = stage_tilt_deg, stage_tilt_azimuth_deg
        self.temperature_c = temperature_c
        for name, text in (("accel_along", accel_along), ("accel_up", accel_up)):
            if len(text) != 2 or text[0] not in "+-" or text[1] not in "xyz":
                raise ValueError(f"{name}={text!r} must be a signed axis (+x, -y, ...)")
        if accel_along[1] == accel_up[1]:
            raise ValueError("accel_along and accel_up must name two axes")
        self.accel_along, self.accel_up = accel_along, accel_up
        self._rng = np.random.default_rng(seed)
        self._earth_along: tuple = (None, 0.0)  # _rate's Earth rate along the axis, and the geometry it is for
        self.vxm = VXMEmulator(time_scale=time_scale, home_switch_steps=0)  # the switch at the true zero
        self.part = SCC1300Emulator(self._rate, lambda t: self.temperature_c, self._accel, powered_at_s=0.0, startup_s=0.0)
        self.bridge = BridgeEmulator(self.part, rate_hz=rate_hz)

    def stage_angle_deg(self, at_s: float | None = None) -> float:
        """The table's true angle, clockwise from its zero, deg: now, or at host time ``at_s``."""
        return -(self.vxm.position if at_s is None else self.vxm.position_at(at_s)) / STEPS_PER_DEG

    def heading_deg(self, at_s: float | None = None) -> float:
        """The sensing axis' true heading, deg: now, or at host time ``at_s``."""
        return self.heading_of_zero_deg + self.stage_angle_deg(at_s)

    def frame_enu(self, at_s: float | None = None) -> np.ndarray:
        """The plate's axes (now, or at host time ``at_s``) as the columns of a matrix, in
        east-north-up coordinates."""
        h = math.radians(self.heading_deg(at_s))
        level = np.array([[math.sin(h), -math.cos(h), 0.0],
                          [math.cos(h), math.sin(h), 0.0],
                          [0.0, 0.0, 1.0]])  # columns: along the sensing axis, to its left, up
        t, a = math.radians(self.stage_tilt_deg), math.radians(self.stage_tilt_azimuth_deg)
        k = np.array([-math.cos(a), math.sin(a), 0.0])  # up x (the lean's horizontal direction)
        kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        tilt = np.eye(3) + math.sin(t) * kx + (1.0 - math.cos(t)) * kx @ kx
        return tilt @ level

    def _rate(self, t: float) -> float:
        # the Earth rate along the axis is the same at every sample while the table stands (most
        # of them, a thousand a second): worked out again only when the geometry changed
        key = (self.heading_deg(t), self.latitude_deg, self.stage_tilt_deg, self.stage_tilt_azimuth_deg)
        cached = self._earth_along  # (key, rate): one object, whichever thread reads it
        if cached[0] != key:
            lat = math.radians(self.latitude_deg)
            earth_enu = EARTH_RATE_DEG_S * np.array([0.0, math.cos(lat), math.sin(lat)])
            cached = self._earth_along = (key, float(self.frame_enu(t)[:, 0] @ earth_enu))
        return cached[1] + self.bias_deg_s + self.noise_deg_s * float(self._rng.standard_normal())

    def part_axes_enu(self, at_s: float | None = None) -> np.ndarray:
        """The part's accelerometer axes x, y, z (now, or at host time ``at_s``) as the columns of
        a matrix, east-north-up."""
        plate = self.frame_enu(at_s)
        cols = {}
        for name, text in (("along", self.accel_along), ("up", self.accel_up)):
            axis = "xyz".index(text[1])
            cols[axis] = (1.0 if text[0] == "+" else -1.0) * plate[:, 0 if name == "along" else 2]
        third = ({0, 1, 2} - set(cols)).pop()
        # right-handed: x = y cross z, y = z cross x, z = x cross y
        cols[third] = np.cross(cols[(third + 1) % 3], cols[(third + 2) % 3])
        return np.column_stack([cols[0], cols[1], cols[2]])

    def _accel(self, t: float) -> tuple[float, float, float]:
        """The specific force along the part's axes (+1 g up at rest), g, with the readings' noise."""
        f = np.array([0.0, 0.0, 1.0]) @ self.part_axes_enu(t)
        noise = 0.0005 * self._rng.standard_normal(3)
        return float(f[0] + noise[0]), float(f[1] + noise[1]), float(f[2] + noise[2])

    def rig_toml(self, *, sensor: str = "scc1300-d02", latitude_deg: float | None = None) -> str:
        """A hardware rig file for the lab's two ports."""
        lat = self.latitude_deg if latitude_deg is None else latitude_deg
        return (f'[rig]\nkind = "hardware"\nlatitude_deg = {lat!r}\nsensor = "{sensor}"\n\n'
                f'[stage]\ndriver = "vxm"\nport = "{self.vxm.port}"\nposition_sd_deg = 0.005\n\n'
                f'[gyro]\ndriver = "scc1300"\ntransport = "bridge"\nport = "{self.bridge.port}"\n'
                f'rate_hz = {self.bridge.rate_hz!r}\naccel_along = "{self.accel_along}"\n'
                f'accel_up = "{self.accel_up}"\n')

    def close(self) -> None:
        """Stop both devices."""
        self.bridge.close()
        self.vxm.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
