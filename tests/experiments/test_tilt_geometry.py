"""The tilt's sign and size from first principles (issue 20).

Everything physical here is built in this file from vectors, in a local east-north-up frame: the
Earth-rate vector ``Omega (0, cos lat, sin lat)``, the rotation axis leaning by ``t`` toward east
(a rotation matrix written out here), the sensing axis at each stage angle, and the specific
force an accelerometer reads at rest, ``+1 g`` up (the reaction to gravity: an axis raised by
``e`` reads ``+sin e``).  Nothing of the package's simulator, emulator, Earth model or
``core.tilt`` is imported: a rig of this file's own hands those samples and readings to the seek
through the public interfaces (``api.Seek``, ``api.run_experiment``), as a real rig would.

Geometry says (derived in the test's notes below): an axis leaning toward east lowers the
sensing axis at east and raises it at west, the reversal pair there differs by
``-2 Omega sin(lat) t`` and a level model reads the heading ``asin(tan(lat) t)`` east of the
truth; with the compensation the bias vanishes; a gyro g-sensitivity ``k_g`` that the sensor file
does not state leaves ``asin(k_g t / (Omega cos lat))``.

The data are noise-free, so each figure is exact up to the estimator's own numerics and prior.
The old accelerometer model (gravity on x, ``a_x = -sin e``) fails this test: its compensation
doubled the error instead of removing it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrocompass import api
from gyrocompass.devices.interfaces import GyroBlock

OMEGA_DEG_S = math.degrees(7.292115e-5)  # WGS84, written out
LAT = 61.449
TILT_DEG = 0.5
HEADING_OF_ZERO_DEG = 90.0  # the stage zero points east (the seek's stated prior)
RATE_HZ = 10.0
ACCEL_HZ = 10.0


def _rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Right-handed rotation about a unit axis (Rodrigues)."""
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * kx + (1 - math.cos(angle_rad)) * kx @ kx


class VectorRig:
    """A rig whose stage turns instantly and whose gyro and accelerometer report exactly what the
    vectors say: the plate's frame is the level frame at the heading, turned by the axis' tilt."""

    def __init__(self, *, tilt_deg: float, lean_azimuth_deg: float, g_sens_deg_s_per_g: float = 0.0,
                 accel_bias_g=(0.002, -0.001, 0.0)) -> None:
        up = np.array([0.0, 0.0, 1.0])
        lean = np.array([math.sin(math.radians(lean_azimuth_deg)), math.cos(math.radians(lean_azimuth_deg)), 0.0])
        # the rotation that takes the vertical to lean by tilt toward the azimuth: about up x lean
        self.tilt = _rotation(np.cross(up, lean), math.radians(tilt_deg))
        assert (self.tilt @ up) @ lean > 0  # it leans toward the azimuth, not away
        lat = math.radians(LAT)
        self.earth = OMEGA_DEG_S * np.array([0.0, math.cos(lat), math.sin(lat)])
        self.specific_force_g = up  # at rest the accelerometer reads the reaction to gravity
        self.g_sens, self.accel_bias = g_sens_deg_s_per_g, np.asarray(accel_bias_g)
        self._t = 0.0
        self._last_read = 0.0
        self._angle = 0.0
        rig = self

        class Clock:
            def now_s(self):
                return rig._t

            def sleep(self, s):
                rig._t += s

        class Stage:
            def move_to(self, a):
                rig.gyro.read()  # the samples of the move are thrown away with it
                rig._angle = float(a)

            def wait_until_stopped(self, timeout_s):
                pass

            def is_moving(self):
                return False

            def angle_deg(self):
                return rig._angle

            def home(self, timeout_s):
                rig._angle = 0.0

            def stop(self):
                pass

            def describe(self):
                return {"kind": "vector-stage"}

            def close(self):
                pass

        class Gyro:
            sample_rate_hz = RATE_HZ

            def read(self):
                n = int(math.floor((rig._t - rig._last_read) * RATE_HZ + 1e-9))
                t = rig._last_read + np.arange(1, n + 1) / RATE_HZ
                rig._last_read += n / RATE_HZ
                rate = np.full(n, rig.gyro_rate_deg_s())
                return GyroBlock(t, rate, t[::5].copy(), np.full(t[::5].size, 25.0), np.zeros(n, dtype=np.int16))

            def describe(self):
                return {"kind": "vector-gyro"}

            def close(self):
                pass

        class Accel:
            def readings_g(self, duration_s):
                t0 = rig._t
                rig._t += duration_s
                n = max(1, int(duration_s * ACCEL_HZ + 1e-9))
                out = np.empty((n, 4))
                out[:, 0] = t0 + np.arange(1, n + 1) / ACCEL_HZ
                out[:, 1:] = rig.accel_g()
                return out

            def mean_g(self, duration_s):
                return tuple(self.readings_g(duration_s)[:, 1:].mean(axis=0))

        self.clock, self.stage, self.gyro, self.accelerometer = Clock(), Stage(), Gyro(), Accel()

    def plate_axes(self) -> np.ndarray:
        """Columns: the sensing axis, the axis to its left, and up, east-north-up."""
        h = math.radians(HEADING_OF_ZERO_DEG + self._angle)
        level = np.column_stack([[math.sin(h), math.cos(h), 0.0], [-math.cos(h), math.sin(h), 0.0], [0.0, 0.0, 1.0]])
        return self.tilt @ level

    def gyro_rate_deg_s(self) -> float:
        axes = self.plate_axes()
        along = axes[:, 0]
        return float(along @ self.earth + self.g_sens * (along @ self.specific_force_g))

    def accel_g(self) -> np.ndarray:
        return self.plate_axes().T @ self.specific_force_g + self.accel_bias

    def describe(self):
        return {"kind": "vector-rig"}

    def state_dict(self):
        return {}

    def load_state_dict(self, state):
        pass

    def prepare(self, *, timeout_s):
        pass

    def reacquire(self, last_angle_deg, *, timeout_s):
        pass

    def close(self):
        pass


def _error_deg(*, compensate: bool, estimator: str, g_sens_true: float = 0.0, g_sens_told: float = 0.0,
               duration_h: float = 3.0) -> float:
    spec = api.load_sensor("scc1300-d02").at_rate(RATE_HZ).with_changes(g_sensitivity_deg_s_per_g=g_sens_told)
    rig = VectorRig(tilt_deg=TILT_DEG, lean_azimuth_deg=90.0, g_sens_deg_s_per_g=g_sens_true)
    cfg = api.SeekConfig(latitude_deg=LAT, sensor=spec, dwell_s=300.0, settle_s=0.0, duration_s=duration_h * 3600.0,
                         estimator=estimator, tilt_compensation=compensate, prior_heading_deg=HEADING_OF_ZERO_DEG)
    out = api.run_experiment(api.Seek(cfg), rig, [api.NullSink()])
    err = (out.typed.heading_deg - HEADING_OF_ZERO_DEG + 180.0) % 360.0 - 180.0
    return float(err)


def test_the_geometry_itself():
    """The test's own vectors: leaning toward east lowers the sensing axis at east, raises it at
    west, and the accelerometer along it reads that elevation's sine."""
    rig = VectorRig(tilt_deg=TILT_DEG, lean_azimuth_deg=90.0, accel_bias_g=(0, 0, 0))
    t = math.radians(TILT_DEG)
    for angle, expect_up in ((0.0, -math.sin(t)), (180.0, math.sin(t)), (90.0, 0.0), (270.0, 0.0)):
        rig._angle = angle  # stage zero points east
        along = rig.plate_axes()[:, 0]
        assert along[2] == pytest.approx(expect_up, abs=1e-12)
        assert rig.accel_g()[0] == pytest.approx(expect_up, abs=1e-12)
    rig._angle = 0.0
    east, west = rig.gyro_rate_deg_s(), (rig.__setattr__("_angle", 180.0), rig.gyro_rate_deg_s())[1]
    assert east - west == pytest.approx(-2 * OMEGA_DEG_S * math.sin(math.radians(LAT)) * math.sin(t), rel=1e-9)


@pytest.mark.parametrize("estimator", ["best", "paper-ekf"])
def test_uncompensated_bias_is_tan_lat_times_tilt_and_the_compensation_removes_it(estimator):
    expected = math.degrees(math.asin(math.tan(math.radians(LAT)) * math.radians(TILT_DEG)))  # +0.919 deg: east
    off = _error_deg(compensate=False, estimator=estimator)
    on = _error_deg(compensate=True, estimator=estimator)
    assert off == pytest.approx(expected, rel=0.03), off
    assert abs(on) < 0.02 * expected, on  # was +2x expected with the gravity-on-x model


def test_a_g_sensitivity_is_removed_when_stated_and_left_when_not():
    k_g = 0.004  # deg/s per g of specific force along the sensing axis
    residual = math.degrees(math.asin(k_g * math.radians(TILT_DEG) / (OMEGA_DEG_S * math.cos(math.radians(LAT)))))
    assert residual > 0.5
    stated = _error_deg(compensate=True, estimator="best", g_sens_true=k_g, g_sens_told=k_g)
    unstated = _error_deg(compensate=True, estimator="best", g_sens_true=k_g, g_sens_told=0.0)
    assert abs(stated) < 0.02 * residual, stated
    assert unstated == pytest.approx(residual, rel=0.03), unstated
