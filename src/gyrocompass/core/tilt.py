"""The tilt of the stage's rotation axis from the accelerometer, and what it costs the heading.

The paper leaves levelling out of scope (section 5).  A sensing axis on a stage whose rotation
axis leans by ``t`` toward the stage angle ``phi`` rises above the horizontal by
``e(theta) = t cos(theta - phi)`` at stage angle ``theta`` (small angles), and its accelerometer
(x along the sensing axis, y to its left, z up) sees gravity through it::

    a_x(theta) = c_x - t cos(theta - phi),     a_y(theta) = c_y + t sin(theta - phi)     (g)

The constants ``c_x, c_y`` hold the sensor's own mounting and the accelerometer's biases; they do
not turn with the stage, so dwelling at several stage angles separates them from the axis tilt:
with ``u = t cos phi`` and ``v = t sin phi`` both axes are linear in ``(c_x, c_y, u, v)``, fitted by
least squares (at least three distinct angles; four a quarter turn apart make it well posed).

The gyro then senses the vertical Earth rate ``Omega_e sin(lat)`` through ``e(theta)``, which the
180-degree difference of eq. 3 doubles instead of cancelling; near east the heading error is
``tan(lat) e`` (rad), at most ``tan(lat) t``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG


@dataclass(frozen=True)
class TiltFit:
    """The fitted tilt of the rotation axis.

    Attributes
    ----------
    tilt_deg : float
        How far the rotation axis leans from the vertical, deg.
    toward_stage_deg : float
        The stage angle at which the sensing axis points highest, deg in [0, 360).
    tilt_sd_deg : float
        The tilt's standard uncertainty from the fit's residuals, deg (NaN with no redundancy).
    offsets_g : tuple of float
        ``(c_x, c_y)``: what does not turn with the stage (mounting, accelerometer bias), g.
    """

    tilt_deg: float
    toward_stage_deg: float
    tilt_sd_deg: float
    offsets_g: tuple[float, float]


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
    th = np.asarray(stage_angle_deg, dtype=float) * RAD_PER_DEG
    ax, ay = np.asarray(accel_x_g, dtype=float), np.asarray(accel_y_g, dtype=float)
    if not (th.shape == ax.shape == ay.shape) or th.ndim != 1:
        raise ValueError("the stage angles and the two accelerations must be arrays of one length")
    if not (np.all(np.isfinite(th)) and np.all(np.isfinite(ax)) and np.all(np.isfinite(ay))):
        raise ValueError("the stage angles and accelerations must be finite")
    if np.unique(np.round(np.mod(th * DEG_PER_RAD, 360.0), 6)).size < 3:
        raise ValueError("the tilt needs the stage at three or more distinct angles (four a quarter turn apart)")
    n = th.size
    c, s = np.cos(th), np.sin(th)
    one, zero = np.ones(n), np.zeros(n)
    # rows: a_x = c_x - u cos - v sin ; a_y = c_y + u sin - v cos
    a = np.vstack([np.column_stack([one, zero, -c, -s]), np.column_stack([zero, one, s, -c])])
    y = np.concatenate([ax, ay])
    p, *_ = np.linalg.lstsq(a, y, rcond=None)
    u, v = p[2], p[3]
    tilt = math.hypot(u, v)
    dof = 2 * n - 4
    if dof > 0:
        resid = y - a @ p
        s2 = float(resid @ resid) / dof
        cov = s2 * np.linalg.inv(a.T @ a)
        # u and v have the same variance in a balanced design; the tilt's is theirs
        sd = math.sqrt(max(0.0, (cov[2, 2] + cov[3, 3]) / 2))
    else:
        sd = math.nan
    return TiltFit(float(tilt * DEG_PER_RAD), float(math.degrees(math.atan2(v, u)) % 360.0), float(sd * DEG_PER_RAD),
                   (float(p[0]), float(p[1])))


def heading_error_bound_deg(tilt_deg: float, latitude_deg: float) -> float:
    """The largest heading error a tilt causes near east through the vertical Earth rate, deg
    (``tan(lat) t``, see the module notes)."""
    return abs(math.tan(latitude_deg * RAD_PER_DEG)) * abs(tilt_deg)
