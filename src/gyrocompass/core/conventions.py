"""Units and sign conventions: the contract every other module cites.

Frames and signs
----------------
- The gyro's sensing axis lies in the local horizontal plane (the paper's setup, section 2.2).
- Heading ``psi`` is the angle of the sensing axis from true north, **clockwise positive seen
  from above** (north = 0, east = +90 deg, south = 180 deg, west = 270 deg = -90 deg).
- A positive gyro rate is a rotation about the sensing axis by the right-hand rule.  With this
  convention a leveled axis pointing north senses ``+Omega_e cos(lat)`` and one pointing east
  senses zero (eq. (2a) of Iozan et al. 2012).
- Latitude is geodetic, north positive, in [-90, 90] deg.
- A stage angle is the stage's rotation from its zero, clockwise positive seen from above, so the
  sensing-axis heading is ``heading_of_stage_zero + stage_angle``.
- The rig's frame turns with the stage: x along the gyro's positive sensing axis, z up along the
  rotation axis, y = z x x to the left of x (right-handed).
- An accelerometer reads specific force, the reaction to gravity, in g: at rest an axis pointing
  up reads +1 g and one raised by ``e`` above the horizontal ``+sin e``.  A part's own axes are
  turned into the rig's by :class:`AccelAxes` (which part axis, with its sign, lies along x and
  which points up), declared in the rig file.

Units
-----
Degrees, seconds and hours at the user's edge; radians and seconds inside the numerical core.
Every physical quantity carries its unit in its name (``rate_deg_s``, ``arw_deg_rth``,
``tau_s``); conversions go through the constants below, never an inline ``* 3600``.
"""

from __future__ import annotations

import math

import numpy as np

SECONDS_PER_HOUR = 3600.0
SQRT_SECONDS_PER_HOUR = 60.0  # sqrt(3600 s/h): converts per-sqrt(s) to per-sqrt(h)
DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0

#: The largest angle taken as a heading, an offset or an azimuth, deg (about 2800 turns; 400 is
#: 40): beyond it a float cannot hold a stage angle added to it (1e308 + 90 == 1e308), and every
#: position of a run would sense the same rate.
MAX_ANGLE_DEG = 1e6
MDEG_PER_DEG = 1000.0

#: Rate units understood at the edge, as the factor that turns one unit into deg/s.
RATE_UNITS_TO_DEG_S: dict[str, float] = {
    "deg/s": 1.0,
    "rad/s": DEG_PER_RAD,
    "deg/h": 1.0 / SECONDS_PER_HOUR,
    "mdeg/s": 1.0 / MDEG_PER_DEG,
}

#: Accelerometer units, to m/s^2 (standard gravity 9.80665 m/s^2).
STANDARD_GRAVITY_M_S2 = 9.80665
ACCEL_UNITS_TO_M_S2: dict[str, float] = {"m/s^2": 1.0, "g": STANDARD_GRAVITY_M_S2, "mg": 1e-3 * STANDARD_GRAVITY_M_S2}

#: Column-name suffixes that declare an acceleration unit (``accel_x_g`` is in g).
ACCEL_UNIT_SUFFIXES: dict[str, str] = {
    "_m_s2": "m/s^2", "_g": "g", "_mg": "mg",
    # sensor_msgs/Imu fields as ROS CSV exports name them: m/s^2 by REP 103
    "linear_acceleration.x": "m/s^2", "linear_acceleration.y": "m/s^2", "linear_acceleration.z": "m/s^2",
}

#: The angle unit of each rate unit times seconds (TDEV's unit).
ANGLE_UNIT_OF_RATE: dict[str, str] = {"deg/s": "deg", "rad/s": "rad", "deg/h": "deg s/h", "mdeg/s": "mdeg",
                                      "m/s^2": "m/s", "g": "g s", "mg": "mg s"}

#: Column-name suffixes that declare a rate unit (``gyro_x_rad_s`` is in rad/s).
RATE_UNIT_SUFFIXES: dict[str, str] = {
    "_deg_s": "deg/s",
    "_rad_s": "rad/s",
    "_deg_h": "deg/h",
    "_mdeg_s": "mdeg/s",
    "_dps": "deg/s",
    # sensor_msgs/Imu fields as ROS CSV exports name them: rad/s by REP 103
    "angular_velocity.x": "rad/s",
    "angular_velocity.y": "rad/s",
    "angular_velocity.z": "rad/s",
}


def rate_to_deg_s(values, units: str):
    """Convert a rate from ``units`` (one of :data:`RATE_UNITS_TO_DEG_S`) to deg/s."""
    try:
        factor = RATE_UNITS_TO_DEG_S[units]
    except KeyError:
        allowed = ", ".join(RATE_UNITS_TO_DEG_S)
        raise ValueError(f"units={units!r} is not a known rate unit; allowed: {allowed}") from None
    return values * factor if factor != 1.0 else values


def deg_s_to_deg_h(rate_deg_s):
    """deg/s to deg/h."""
    return rate_deg_s * SECONDS_PER_HOUR


def deg_h_to_deg_s(rate_deg_h):
    """deg/h to deg/s."""
    return rate_deg_h / SECONDS_PER_HOUR


def deg_rts_to_deg_rth(value_deg_rts):
    """Angle random walk: deg/sqrt(s) (= deg/s/sqrt(Hz)) to deg/sqrt(h)."""
    return value_deg_rts * SQRT_SECONDS_PER_HOUR


def deg_rth_to_deg_rts(value_deg_rth):
    """Angle random walk: deg/sqrt(h) to deg/sqrt(s)."""
    return value_deg_rth / SQRT_SECONDS_PER_HOUR


def deg_s_rts_to_deg_h_rth(value):
    """Rate random walk: deg/s/sqrt(s) to deg/h/sqrt(h)."""
    return value * SECONDS_PER_HOUR * SQRT_SECONDS_PER_HOUR


def arw_deg_rth_to_rad_s_rthz(value_deg_rth):
    """Angle random walk in deg/sqrt(h) as the continuous-time noise density of Kalibr and
    imu_utils, rad/s/sqrt(Hz) (numerically rad/sqrt(s): divide by 60 and convert degrees)."""
    return value_deg_rth * RAD_PER_DEG / SQRT_SECONDS_PER_HOUR


def rrw_deg_h_rth_to_rad_s2_rthz(value_deg_h_rth):
    """Rate random walk in deg/h/sqrt(h) as Kalibr's bias random walk, rad/s^2/sqrt(Hz)
    (numerically rad/s/sqrt(s): divide by 3600 x 60 and convert degrees)."""
    return value_deg_h_rth * RAD_PER_DEG / (SECONDS_PER_HOUR * SQRT_SECONDS_PER_HOUR)


def deg_h_rth_to_deg_s_rts(value):
    """Rate random walk: deg/h/sqrt(h) to deg/s/sqrt(s)."""
    return value / (SECONDS_PER_HOUR * SQRT_SECONDS_PER_HOUR)


def deg_s2_to_deg_h2(value):
    """Rate ramp: deg/s^2 to deg/h^2."""
    return value * SECONDS_PER_HOUR**2


def two_sigma_deg(var_rad2: float) -> float:
    """The 2-sigma every result quotes, deg, of an angle's variance in rad^2."""
    return 2.0 * math.sqrt(var_rad2) * DEG_PER_RAD


def wrap_deg_180(angle_deg):
    """Wrap an angle to [-180, 180) deg (a float for a float, an array for an array)."""
    if type(angle_deg) is float:  # the same floor modulo as numpy's, without its call overhead
        return (angle_deg + 180.0) % 360.0 - 180.0
    return (np.asarray(angle_deg) + 180.0) % 360.0 - 180.0


def wrap_deg_360(angle_deg):
    """Wrap an angle to [0, 360) deg (a float for a float, an array for an array)."""
    if type(angle_deg) is float:
        return angle_deg % 360.0
    return np.asarray(angle_deg) % 360.0


def wrap_rad_pi(angle_rad):
    """Wrap an angle to [-pi, pi) rad (a float for a float, an array for an array)."""
    if type(angle_rad) is float:
        return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi
    return (np.asarray(angle_rad) + math.pi) % (2.0 * math.pi) - math.pi


_AXIS_NAMES = ("x", "y", "z")


def _signed_axis(text: str, what: str) -> tuple[int, float]:
    t = str(text).strip().lower()
    if len(t) == 2 and t[0] in "+-" and t[1] in _AXIS_NAMES:
        return _AXIS_NAMES.index(t[1]), (1.0 if t[0] == "+" else -1.0)
    raise ValueError(f"{what}={text!r} must name one of the part's axes with its sign: +x, -x, +y, -y, +z or -z")


class AccelAxes:
    """Where a part's accelerometer axes lie on the rig, and its readings turned into the rig's frame.

    Parameters
    ----------
    along : str
        The part's axis (with sign) that points along the gyro's positive sensing axis, the rig's x:
        ``"+x"``, ``"-y"``, ...
    up : str
        The part's axis (with sign) that points up along the rotation axis, the rig's z.

    The rig's y is ``z x x`` (to the left of the sensing axis); the part's axes are taken to be
    right-handed, as an accelerometer's are, so its third axis lies along ``+-y`` and carries the
    sign that makes it so.

    Raises
    ------
    ValueError
        A name that is not a signed axis, or ``along`` and ``up`` on one axis.
    """

    def __init__(self, along: str = "+x", up: str = "+z") -> None:
        ia, sa = _signed_axis(along, "accel_along")
        iu, su = _signed_axis(up, "accel_up")
        if ia == iu:
            raise ValueError(f"accel_along={along!r} and accel_up={up!r} name one axis: they must be perpendicular")
        ex = np.zeros(3)
        ex[ia] = sa
        ez = np.zeros(3)
        ez[iu] = su
        #: rows: the rig's x, y, z as directions in the part's axes, so ``rig = matrix @ part``
        self.matrix = np.vstack([ex, np.cross(ez, ex), ez])
        self.along, self.up = f"{'+' if sa > 0 else '-'}{_AXIS_NAMES[ia]}", f"{'+' if su > 0 else '-'}{_AXIS_NAMES[iu]}"

    @property
    def left(self) -> str:
        """The part's axis (with sign) that points to the rig's y, to the left of the sensing axis."""
        row = self.matrix[1]
        i = int(np.argmax(np.abs(row)))
        return f"{'+' if row[i] > 0 else '-'}{_AXIS_NAMES[i]}"

    def rows_to_rig(self, readings) -> np.ndarray:
        """Rows ``(t_s, x, y, z)`` of the part's axes as rows of the rig's axes (the times kept)."""
        a = np.asarray(readings, dtype=float).reshape(-1, 4)
        out = a.copy()
        out[:, 1:] = a[:, 1:] @ self.matrix.T
        return out

    def describe(self) -> dict[str, str]:
        """The mapping in words: which part axis lies along the rig's x, y and z."""
        return {"along_sensing_axis": self.along, "left": self.left, "up": self.up}
