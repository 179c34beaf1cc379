"""A stage's move under a speed and an acceleration limit: the one home of its timing.

A turn of ``d`` deg accelerates at ``a`` to the top speed ``v``, cruises, and decelerates at
``a``; a turn too short to reach ``v`` (``d < v^2 / a``) is a triangle that peaks at
``sqrt(a d)``.  The simulator moves its stage along this profile and the planner counts its
dead time from it.
"""

from __future__ import annotations

import math

import numpy as np


def trapezoid(turn_deg, speed_deg_s: float, accel_deg_s2: float):
    """The profile of a turn: ``(accelerating s, cruising s, peak rate deg/s)``; the move takes
    twice the first and the second (floats for a float, arrays for an array)."""
    if isinstance(turn_deg, np.ndarray):  # a batch of runs: the same profile, element by element
        dist = np.abs(turn_deg)
        tri = dist < speed_deg_s * speed_deg_s / accel_deg_s2
        t_tri = np.sqrt(dist / accel_deg_s2)
        acc_s = np.where(tri, t_tri, speed_deg_s / accel_deg_s2)
        flat_s = np.where(tri, 0.0, (dist - speed_deg_s * speed_deg_s / accel_deg_s2) / speed_deg_s)
        peak = np.where(tri, accel_deg_s2 * t_tri, speed_deg_s)
        zero = dist == 0
        return np.where(zero, 0.0, acc_s), np.where(zero, 0.0, flat_s), np.where(zero, 0.0, peak)
    d, v, a = abs(turn_deg), speed_deg_s, accel_deg_s2
    if d == 0:
        return 0.0, 0.0, 0.0
    if d < v * v / a:  # triangular
        t_acc = math.sqrt(d / a)
        return t_acc, 0.0, a * t_acc
    return v / a, (d - v * v / a) / v, v


#: A constant-rate turn one way without end is commanded in legs of this many degrees (a move's
#: target is not wrapped).
ONE_WAY_LEG_DEG = 3600.0


def turn_gain(span_deg: float) -> float:
    """The mean of ``cos`` over a turn of ``span_deg`` about its middle, relative to ``cos`` of the
    middle: ``sin(x) / x``, ``x = span / 2`` (rad)."""
    x = 0.5 * math.radians(abs(span_deg))
    return 1.0 if x == 0.0 else math.sin(x) / x


def leg_turn_deg(travel_deg: float) -> float:
    """How far one leg of a constant-rate turn goes: the travel, or :data:`ONE_WAY_LEG_DEG` one way
    (a travel of 0)."""
    return travel_deg if travel_deg > 0 else ONE_WAY_LEG_DEG


def cruise_segments(turn_deg: float, rate_deg_s: float, accel_deg_s2: float, settle_s: float,
                    segment_deg: float) -> tuple[float, int, float]:
    """A constant-rate turn cut into segments (carouseling): the turn of ``turn_deg`` at
    ``rate_deg_s`` ramps up for ``t_ramp`` s and cruises; after ``settle_s`` more, its cruise is
    cut into the most whole segments of at least ``segment_deg / rate_deg_s`` s that fit.

    Returns
    -------
    tuple
        ``(first_start_s, count, segment_s)``: when the first segment starts after the move was
        commanded, how many there are (0 when none fits) and how long each lasts.
    """
    t_ramp, t_cruise, _ = trapezoid(turn_deg, rate_deg_s, accel_deg_s2)
    room = t_cruise - settle_s
    nominal = segment_deg / rate_deg_s
    count = max(0, math.floor(room / nominal + 1e-9))
    return t_ramp + settle_s, count, (room / count if count else nominal)


def cruise_angle_deg(from_deg: float, to_deg: float, rate_deg_s: float, t_ramp_s: float, t_s: float) -> float:
    """The angle ``t_s`` s after a constant-rate turn from ``from_deg`` toward ``to_deg`` was
    commanded, during its cruise: the ramp covers ``rate t_ramp / 2``, the cruise ``rate`` a
    second."""
    sign = 1.0 if to_deg >= from_deg else -1.0
    return from_deg + sign * (0.5 * rate_deg_s * t_ramp_s + rate_deg_s * (t_s - t_ramp_s))
