"""The tilt of the stage's rotation axis from the accelerometer, and what it costs the heading.

The paper leaves levelling out of scope (section 5).  Frames are those of
:mod:`gyrocompass.core.conventions`: the rig's x along the gyro's positive sensing axis, y to its
left, z up (a rig file says which of the part's axes lie there).  An accelerometer reads specific
force, the reaction to gravity: at rest an axis pointing up reads +1 g, one raised by ``e`` above
the horizontal ``+sin e``.

Let the top of the rotation axis lean by ``t`` toward the direction the sensing axis has at stage
angle ``phi``.  The plate is lowest on that side, so at stage angle ``theta`` the sensing axis
rises by ``e(theta) = -t cos(theta - phi)`` and the axis to its left by ``-t sin(theta - phi)``
(small angles), and the accelerometer reads::

    a_x(theta) = c_x - t cos(theta - phi),     a_y(theta) = c_y - t sin(theta - phi)     (g)

The constants ``c_x, c_y`` hold the sensor's own mounting and the accelerometer's biases; they do
not turn with the stage, so dwelling at several stage angles separates them from the axis tilt:
with ``u = t cos phi`` and ``v = t sin phi`` both axes are linear in ``(c_x, c_y, u, v)``, fitted by
least squares (at least three distinct angles; four a quarter turn apart make it well posed).

The gyro then senses the vertical Earth rate ``Omega_e sin(lat) sin e`` through ``e(theta)``,
which the 180-degree difference of eq. 3 doubles instead of cancelling: a rotation axis leaning
toward east by ``t`` lowers the sensing axis at east and raises it at west, so the pair of eq. 3
at east reads ``-2 Omega_e sin(lat) t`` and the heading comes out ``tan(lat) t`` (rad) east of
the truth; near east the error is ``tan(lat) e``, at most ``tan(lat) t``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG
from gyrocompass.core.physics.earth import EARTH_RATE_DEG_S


@dataclass(frozen=True)
class TiltFit:
    """The fitted tilt of the rotation axis.

    Attributes
    ----------
    tilt_deg : float
        How far the rotation axis leans from the vertical, deg.
    toward_stage_deg : float
        The stage angle at which the sensing axis points the way the rotation axis leans (the
        plate's low side, where the sensing axis points lowest), deg in [0, 360).
    tilt_sd_deg : float
        The tilt's standard uncertainty from the fit's residuals, deg (NaN with no redundancy).
    offsets_g : tuple of float
        ``(c_x, c_y)``: what does not turn with the stage (mounting, accelerometer bias), g.
    """

    tilt_deg: float
    toward_stage_deg: float
    tilt_sd_deg: float
    offsets_g: tuple[float, float]


class TiltSums:
    """The least-squares sums of the model in the module notes, a reading at a time.

    The fit needs only ``A^T A`` (4 x 4), ``A^T y``, ``y^T y`` and the count, so an experiment
    that fits the tilt from every dwell's accelerometer mean keeps a few numbers in its state,
    however long it runs.  Angles are kept until three distinct ones were seen.
    """

    def __init__(self) -> None:
        # the rows are (1, 0, -cos, -sin) for a_x and (0, 1, -sin, cos) for a_y, so A^T A is
        # [[n, 0, -C, -S], [0, n, -S, C], [-C, -S, n, 0], [-S, C, 0, n]] with C, S the sums of the
        # angles' cosines and sines: kept as n, C, S, and A^T y as four sums
        self.n = 0
        self.cos_sum = 0.0
        self.sin_sum = 0.0
        self.aty = [0.0, 0.0, 0.0, 0.0]
        self.yty = 0.0
        self.angles: list[float] = []  # the first three distinct angles, deg mod 360

    def add(self, stage_angle_deg: float, accel_x_g: float, accel_y_g: float) -> None:
        """Take the mean accelerations along and across the sensing axis at one stage angle, g."""
        th = float(stage_angle_deg) * RAD_PER_DEG
        c, s = math.cos(th), math.sin(th)
        x, y = float(accel_x_g), float(accel_y_g)
        self.n += 1
        self.cos_sum += c
        self.sin_sum += s
        aty = self.aty
        aty[0] += x
        aty[1] += y
        aty[2] += -c * x - s * y
        aty[3] += -s * x + c * y
        self.yty += x * x + y * y
        if len(self.angles) < 3:
            a = round(float(stage_angle_deg) % 360.0, 6)
            if a not in self.angles:
                self.angles.append(a)

    @property
    def ata(self) -> np.ndarray:
        """``A^T A`` of the readings so far (4 x 4)."""
        n, C, S = float(self.n), self.cos_sum, self.sin_sum
        return np.array([[n, 0.0, -C, -S], [0.0, n, -S, C], [-C, -S, n, 0.0], [-S, C, 0.0, n]])

    def fit(self) -> TiltFit:
        """The fit of the readings so far.

        Raises
        ------
        ValueError
            Before three distinct stage angles.
        """
        if len(self.angles) < 3:
            raise ValueError("the tilt needs the stage at three or more distinct angles (four a quarter turn apart)")
        inv = np.linalg.inv(self.ata)
        aty = np.array(self.aty)
        p = inv @ aty
        u, v = float(p[2]), float(p[3])
        dof = 2 * self.n - 4
        if dof > 0:
            s2 = max(self.yty - float(p @ aty), 0.0) / dof
            # u and v have the same variance in a balanced design; the tilt's is theirs
            sd = math.sqrt(max(0.0, s2 * (inv[2, 2] + inv[3, 3]) / 2))
        else:
            sd = math.nan
        return TiltFit(float(math.hypot(u, v) * DEG_PER_RAD), float(math.degrees(math.atan2(v, u)) % 360.0),
                       float(sd * DEG_PER_RAD), (float(p[0]), float(p[1])))

    def to_list(self) -> list:
        """The sums as plain JSON values."""
        return [self.n, self.cos_sum, self.sin_sum, list(self.aty), self.yty, list(self.angles)]

    @staticmethod
    def from_list(v: list) -> TiltSums:
        """The sums :meth:`to_list` wrote; ValueError when malformed."""
        try:
            n, c, s, aty, yty, angles = v
            out = TiltSums()
            out.n, out.cos_sum, out.sin_sum, out.yty = int(n), float(c), float(s), float(yty)
            out.aty = [float(a) for a in aty]
            out.angles = [float(a) for a in angles][:3]
        except (TypeError, ValueError) as exc:
            raise ValueError(f"malformed tilt sums ({exc})") from None
        values = [out.cos_sum, out.sin_sum, out.yty, *out.aty]
        if out.n < 0 or len(out.aty) != 4 or not all(math.isfinite(x) for x in values):
            raise ValueError("malformed tilt sums")
        return out


def fit_axis_tilt(stage_angle_deg, accel_x_g, accel_y_g) -> TiltFit:
    """Least-squares fit of the model in the module notes.

    Parameters
    ----------
    stage_angle_deg, accel_x_g, accel_y_g : array_like, shape (n,)
        Mean accelerations along the sensing axis and across it at each stage angle, g.

    Raises
    ------
    ValueError
        Fewer than three distinct angles (mod 360), non-finite values, or mismatched lengths.
    """
    th = np.asarray(stage_angle_deg, dtype=float)
    ax, ay = np.asarray(accel_x_g, dtype=float), np.asarray(accel_y_g, dtype=float)
    if not (th.shape == ax.shape == ay.shape) or th.ndim != 1:
        raise ValueError("the stage angles and the two accelerations must be arrays of one length")
    if not (np.all(np.isfinite(th)) and np.all(np.isfinite(ax)) and np.all(np.isfinite(ay))):
        raise ValueError("the stage angles and accelerations must be finite")
    sums = TiltSums()
    for a, x, y in zip(th.tolist(), ax.tolist(), ay.tolist()):
        sums.add(a, x, y)
    return sums.fit()


def tilt_pickup_deg_s_per_g(latitude_deg: float, g_sensitivity_deg_s_per_g: float = 0.0) -> float:
    """What the gyro adds per g of specific force along its sensing axis, as the accelerometer
    reads it (``a_x = +sin e``, see the module notes), deg/s per g.

    Two terms follow the sensing axis' elevation ``e``: the vertical Earth rate
    ``Omega_e sin(lat) sin e`` (eq. 2a with the axis out of the horizontal) and the gyro's
    g-sensitivity ``k_g`` (deg/s per g of specific force along the axis, the quantity an
    accelerometer there reads) times ``sin e``.  With ``sin e = a_x`` the gyro reads
    ``... + (Omega_e sin lat + k_g) a_x``, and subtracting this coefficient times each dwell's mean
    ``a_x`` removes what the tilt adds.  The constant part of ``a_x`` (the mount, the
    accelerometer's bias) then shifts every dwell alike, which the differences of eq. 3 cancel
    and a fitted bias absorbs.
    """
    return float(g_sensitivity_deg_s_per_g) + EARTH_RATE_DEG_S * math.sin(float(latitude_deg) * RAD_PER_DEG)


def heading_error_bound_deg(tilt_deg: float, latitude_deg: float) -> float:
    """The largest heading error a tilt causes near east through the vertical Earth rate, deg
    (``tan(lat) t``, see the module notes)."""
    return abs(math.tan(latitude_deg * RAD_PER_DEG)) * abs(tilt_deg)
