"""A stage's move under a speed and an acceleration limit: the one home of its timing.

A turn of ``d`` deg accelerates at ``a`` to the top speed ``v``, cruises, and decelerates at
``a``; a turn too short to reach ``v`` (``d < v^2 / a``) is a triangle that peaks at
``sqrt(a d)``.  The simulator moves its stage along this profile and the planner counts its
dead time from it.
"""

from __future__ import annotations

import math


def trapezoid(turn_deg: float, speed_deg_s: float, accel_deg_s2: float) -> tuple[float, float, float]:
    """The profile of a turn: ``(accelerating s, cruising s, peak rate deg/s)``; the move takes
    twice the first and the second."""
    d, v, a = abs(turn_deg), speed_deg_s, accel_deg_s2
    if d == 0:
        return 0.0, 0.0, 0.0
    if d < v * v / a:  # triangular
        t_acc = math.sqrt(d / a)
        return t_acc, 0.0, a * t_acc
    return v / a, (d - v * v / a) / v, v
