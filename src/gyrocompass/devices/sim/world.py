"""The simulated world: a clock that never sleeps, the truth, and the stage's motion in time.

Everything simulated reads the same :class:`SimWorld`, so the gyro senses exactly the motion the
stage made.  A simulated rig never waits: ``sleep`` only moves the clock, and 8 simulated hours
take seconds; unless it is paced (:meth:`SimClock.pace`), when it runs a given number of times
faster than real time (a demonstration, or the live view watched as on a bench).
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gyrocompass.core.conventions import DEG_PER_RAD, MAX_ANGLE_DEG, RAD_PER_DEG
from gyrocompass.core.physics.disturbances import SpikeSpec, spike_mean_deg_s, spike_rate_deg_s
from gyrocompass.core.physics.earth import EARTH_RATE_RAD_S, check_latitude_deg
from gyrocompass.core.physics.gyro_model import EnvironmentSpec
from gyrocompass.core.physics.motion import trapezoid


class SimClock:
    """A clock advanced only by :meth:`sleep` (the :class:`~gyrocompass.devices.interfaces.Clock`
    of a simulated rig)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)
        self._time_scale: float | None = None
        self._paced_from = (0.0, 0.0)  # (wall monotonic s, simulated s) when the pacing began

    def now_s(self) -> float:
        """Simulated seconds since the start."""
        return self._t

    def pace(self, time_scale: float | None) -> None:
        """From now on, let simulated time run at most ``time_scale`` times faster than real
        time (1: real time; None: as fast as it computes, the default).  Only the wall time
        changes: every simulated value, and so the session, is the same as unpaced."""
        if time_scale is not None and not (math.isfinite(time_scale) and time_scale > 0):
            raise ValueError(f"time_scale={time_scale} must be a finite number > 0")
        self._time_scale = None if time_scale is None else float(time_scale)
        self._paced_from = (time.monotonic(), self._t)

    def sleep(self, duration_s: float) -> None:
        """Advance the clock by ``duration_s`` (>= 0): at once, or when paced once the wall
        clock has caught up with it."""
        if not (math.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"duration_s={duration_s} must be finite and >= 0")
        self._t += float(duration_s)
        if self._time_scale is not None:
            wall0, sim0 = self._paced_from
            ahead_s = (self._t - sim0) / self._time_scale - (time.monotonic() - wall0)
            if ahead_s > 0:
                time.sleep(ahead_s)


@dataclass(frozen=True)
class Truth:
    """What the simulation knows and an experiment must estimate.

    ``heading_of_zero_deg`` is the true heading of the sensing axis when the stage is at 0
    (clockwise from true north).  ``stage_tilt_deg`` leans the top of the stage's rotation axis
    from the vertical toward the heading ``stage_tilt_azimuth_deg``, so the plate is lowest on
    that side: the sensing axis dips by ``stage_tilt_deg`` when it points there and rises by as
    much when it points the other way.  ``mount_elevation_deg`` raises the sensing axis above the
    stage plate.
    """

    latitude_deg: float
    heading_of_zero_deg: float
    stage_tilt_deg: float = 0.0
    stage_tilt_azimuth_deg: float = 0.0
    mount_elevation_deg: float = 0.0

    def __post_init__(self) -> None:
        check_latitude_deg(self.latitude_deg)
        for name in ("heading_of_zero_deg", "stage_tilt_deg", "stage_tilt_azimuth_deg", "mount_elevation_deg"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f"{name}={v} must be finite (deg)")
            if abs(v) > MAX_ANGLE_DEG:
                raise ValueError(f"{name}={v:g} must lie within +-{MAX_ANGLE_DEG:g} deg (an angle: 400 is 40)")
        if abs(self.stage_tilt_deg) > 10 or abs(self.mount_elevation_deg) > 10:
            raise ValueError("stage_tilt_deg and mount_elevation_deg must lie within [-10, 10] deg of level")

    def as_dict(self) -> dict:
        """The fields as a plain dict."""
        return asdict(self)


def settle_offset_deg(since_s, amplitude_deg: float, time_constant_s: float, frequency_hz: float):
    """How far a stepper's shaft still rings ``since_s`` after its motion ended: a damped
    oscillation of ``amplitude_deg``, deg (floats or arrays)."""
    return amplitude_deg * np.exp(-since_s / time_constant_s) * np.sin(2 * math.pi * frequency_hz * since_s)


#: A simulated move is done (the stage no longer says it is moving) this many time constants of
#: its ring-down after its motion: the settling is part of the move here, where a stepper's
#: controller (the VXM) says it is done at its last step.
SETTLED_AFTER_TIME_CONSTANTS = 5.0


def settled_after_s(amplitude_deg: float, time_constant_s: float) -> float:
    """How long after its motion a simulated move with this ring-down is done, s."""
    return SETTLED_AFTER_TIME_CONSTANTS * time_constant_s if amplitude_deg else 0.0


@dataclass
class _Move:
    t0: float
    start_deg: float
    end_deg: float
    accel_deg_s2: float
    speed_deg_s: float
    settle_amp_deg: float
    settle_tau_s: float
    settle_hz: float

    def __post_init__(self) -> None:
        self.t_acc, self.t_flat, self.peak = trapezoid(self.end_deg - self.start_deg, self.speed_deg_s,
                                                       self.accel_deg_s2)
        self.sign = 1.0 if self.end_deg >= self.start_deg else -1.0
        self.t_motion = 2 * self.t_acc + self.t_flat
        self.t_end = self.t0 + self.t_motion + settled_after_s(self.settle_amp_deg, self.settle_tau_s)

    def _one(self, u: np.ndarray):
        """:meth:`angle_and_rate` of a single time, as arrays of one element."""
        ang, rate = self.at(u.reshape(-1)[0])
        return np.full(u.shape, ang), np.full(u.shape, rate)

    def at(self, x: np.float64):
        """Angle and rate ``x`` s after the move's start: the same operations as
        :meth:`angle_and_rate` on one number (``x`` a numpy float, so the results agree to the bit)."""
        a, ta, tf, vp = self.accel_deg_s2, self.t_acc, self.t_flat, self.peak
        d_acc = 0.5 * a * ta * ta
        settling = False
        g: Any
        r: Any
        if x < ta:
            g, r = 0.5 * a * (x * x), a * x
        elif x < ta + tf:
            g, r = d_acc + vp * (x - ta), vp
        elif x < 2 * ta + tf:
            w = x - ta - tf
            g, r = d_acc + vp * tf + vp * w - 0.5 * a * w * w, vp - a * w
        else:
            g, r, settling = abs(self.end_deg - self.start_deg), 0.0, True
        ang = self.start_deg + self.sign * np.float64(g)
        rate = self.sign * np.float64(r)
        if self.settle_amp_deg and settling:
            s = x - self.t_motion
            env = self.settle_amp_deg * np.exp(-s / self.settle_tau_s)
            wgt = 2 * math.pi * self.settle_hz
            ang += settle_offset_deg(s, self.settle_amp_deg, self.settle_tau_s, self.settle_hz)
            rate += env * (wgt * np.cos(wgt * s) - np.sin(wgt * s) / self.settle_tau_s)
        return ang, rate

    def angle_and_rate(self, t: np.ndarray):
        """Actual angle (deg) and rate (deg/s) at times ``t``."""
        u = t - self.t0
        a, ta, tf, vp = self.accel_deg_s2, self.t_acc, self.t_flat, self.peak
        if u.size == 1:
            return self._one(u)
        ang = np.empty_like(u)
        rate = np.empty_like(u)
        p1 = u < ta
        p2 = (u >= ta) & (u < ta + tf)
        p3 = (u >= ta + tf) & (u < 2 * ta + tf)
        p4 = u >= 2 * ta + tf
        d_acc = 0.5 * a * ta * ta
        ang[p1] = 0.5 * a * u[p1] ** 2
        rate[p1] = a * u[p1]
        ang[p2] = d_acc + vp * (u[p2] - ta)
        rate[p2] = vp
        w = u[p3] - ta - tf
        ang[p3] = d_acc + vp * tf + vp * w - 0.5 * a * w * w
        rate[p3] = vp - a * w
        total = abs(self.end_deg - self.start_deg)
        ang[p4] = total
        rate[p4] = 0.0
        ang = self.start_deg + self.sign * ang
        rate = self.sign * rate
        if self.settle_amp_deg and np.any(p4):
            s = u[p4] - self.t_motion
            env = self.settle_amp_deg * np.exp(-s / self.settle_tau_s)
            wgt = 2 * math.pi * self.settle_hz
            ang[p4] += settle_offset_deg(s, self.settle_amp_deg, self.settle_tau_s, self.settle_hz)
            rate[p4] += env * (wgt * np.cos(wgt * s) - np.sin(wgt * s) / self.settle_tau_s)
        return ang, rate


class SimWorld:
    """Clock, truth, thermal environment and the stage's motion history."""

    def __init__(self, truth: Truth, environment: EnvironmentSpec | None = None, clock: SimClock | None = None, *,
                 spikes: SpikeSpec | None = None, seed: int = 0) -> None:
        self.truth = truth
        self.environment = environment or EnvironmentSpec()
        self.clock = clock or SimClock()
        self.spikes = spikes or SpikeSpec()
        self._seed = int(seed)
        self._moves: list[_Move] = []
        self._starts: list[float] = []  # the moves' start times, for the look-up
        self._rest_deg = 0.0  # actual angle before the first move

    # --- disturbances
    def spike_rate_deg_s(self, t_s: np.ndarray) -> np.ndarray | None:
        """The rate spikes add at the times ``t_s`` (s, increasing), deg/s; None where none does."""
        return spike_rate_deg_s(self.spikes, self._seed, t_s)

    def spike_mean_deg_s(self, t0_s: float, t1_s: float) -> float:
        """The rate spikes add on average over ``[t0_s, t1_s)``, deg/s."""
        return spike_mean_deg_s(self.spikes, self._seed, t0_s, t1_s) if self.spikes.on else 0.0

    # --- motion
    def add_move(self, move: _Move) -> None:
        """Start a move of the shaft (moves long finished are forgotten)."""
        # drop moves long finished: nothing will be asked about them again except the last
        now = self.clock.now_s()
        while len(self._moves) > 1 and self._moves[1].t_end < now - 3600.0:
            self._moves.pop(0)
        self._moves.append(move)
        self._starts = [mv.t0 for mv in self._moves]

    def motion_end_s(self) -> float:
        """When the last move (with its settling) ends, s."""
        return self._moves[-1].t_end if self._moves else -math.inf

    def actual_angle_and_rate(self, t: np.ndarray):
        """The shaft's true angle (deg) and rate (deg/s) at times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        ang = np.full(t.shape, self._rest_deg)
        rate = np.zeros(t.shape)
        if not self._moves:
            return ang, rate
        # moves never overlap (a move starts only once the last one ended), so each time belongs
        # to the last move that started before it: look that one up instead of scanning them all
        if t.size == 1:
            i = bisect.bisect_right(self._starts, float(t.reshape(-1)[0])) - 1
            return self._moves[i].angle_and_rate(t) if i >= 0 else (ang, rate)
        which = np.searchsorted(np.array(self._starts), t, side="right") - 1
        lo, hi = int(which.min()), int(which.max())
        if lo == hi and lo >= 0:
            return self._moves[lo].angle_and_rate(t)
        for i in range(max(lo, 0), hi + 1):
            sel = which == i
            if np.any(sel):
                a, r = self._moves[i].angle_and_rate(t[sel])
                ang[sel] = a
                rate[sel] = r
        return ang, rate

    def state_dict(self) -> dict:
        """The clock, the moves that can still be asked about and the rest angle."""
        return {"clock_s": self.clock.now_s(), "rest_deg": self._rest_deg,
                "moves": [[mv.t0, mv.start_deg, mv.end_deg, mv.accel_deg_s2, mv.speed_deg_s, mv.settle_amp_deg,
                           mv.settle_tau_s, mv.settle_hz] for mv in self._moves]}

    def load_state_dict(self, state: dict) -> None:
        """Continue from :meth:`state_dict`; ValueError when malformed."""
        try:
            clock_s = float(state["clock_s"])
            rest = float(state["rest_deg"])
            moves = [_Move(*(float(v) for v in m)) for m in state["moves"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"simulated world: malformed state ({exc})") from None
        if not math.isfinite(clock_s) or clock_s < 0:
            raise ValueError(f"simulated world: clock_s={clock_s} must be finite and >= 0")
        self.clock._t = clock_s
        self._rest_deg = rest
        self._moves = moves
        self._starts = [mv.t0 for mv in moves]

    def is_static(self, t0: float, t1: float) -> bool:
        """Whether the shaft is at rest from ``t0`` to ``t1``."""
        return not self._moves or self._moves[-1].t_end <= t0

    def actual_angle_deg(self, t: float) -> float:
        """The shaft's true angle at time ``t``, deg."""
        i = bisect.bisect_right(self._starts, float(t)) - 1
        if i < 0:
            return self._rest_deg
        mv = self._moves[i]
        return float(mv.at(np.float64(t) - mv.t0)[0])

    # --- physics of the sensing axis
    def elevation_deg(self, stage_angle_deg):
        """Elevation of the sensing axis above the horizontal at a stage angle (the stage's tilt and
        the mount's), deg: a float for a float (in plain floats, for one dwell), else an array.

        The level frame at the axis' heading ``h`` (x along it, z up) raised by the mount's ``m``
        and then turned by ``t`` about the horizontal axis that leans the vertical toward the
        azimuth ``A`` (Rodrigues' formula) puts the sensing axis at
        ``sin e = sin m cos t - sin t cos m cos(h - A)``: exact, not a small-angle form.
        """
        tr = self.truth
        xp, angle = (math, stage_angle_deg) if isinstance(stage_angle_deg, float) else (np, np.asarray(stage_angle_deg))
        heading = tr.heading_of_zero_deg + angle
        m, t = tr.mount_elevation_deg * RAD_PER_DEG, tr.stage_tilt_deg * RAD_PER_DEG
        up = (math.sin(m) * math.cos(t)
              - math.sin(t) * math.cos(m) * xp.cos((heading - tr.stage_tilt_azimuth_deg) * RAD_PER_DEG))
        return DEG_PER_RAD * xp.arcsin(up) if xp is np else DEG_PER_RAD * math.asin(up)

    def specific_force_g(self, stage_angle_deg):
        """The specific force on the sensor at a stage angle along the rig's axes (x along the
        sensing axis, y to its left, z up: :mod:`gyrocompass.core.conventions`), g.

        At rest an accelerometer reads the reaction to gravity, ``+gravity_g`` up, so each axis
        reads ``gravity_g`` times its own upward component: the sensing axis' is ``sin e``
        (:meth:`elevation_deg`); the same rotation takes the level frame's left axis to
        ``-sin t sin(h - A)`` and its up axis (raised by the mount) to
        ``cos m cos t + sin m sin t cos(h - A)``.
        """
        tr = self.truth
        scalar = not isinstance(stage_angle_deg, np.ndarray)  # arrays: the runs of a batch
        xp: Any = math if scalar else np
        h = (tr.heading_of_zero_deg + (float(stage_angle_deg) if scalar else stage_angle_deg)
             - tr.stage_tilt_azimuth_deg) * RAD_PER_DEG
        m, t = tr.mount_elevation_deg * RAD_PER_DEG, tr.stage_tilt_deg * RAD_PER_DEG
        g = self.environment.gravity_g
        x = math.sin(m) * math.cos(t) - math.sin(t) * math.cos(m) * xp.cos(h)
        y = -math.sin(t) * xp.sin(h)
        z = math.cos(m) * math.cos(t) + math.sin(m) * math.sin(t) * xp.cos(h)
        return g * x, g * y, g * z

    def _axis_north_up(self, stage_angle_deg, xp):
        """The sensing axis' north and up components (east-north-up, unit length) at a stage
        angle: the level stage's axis at heading ``h`` raised by the mount's ``m``, tipped by
        the tilt ``t`` about the horizontal axis ``(-cos A, sin A, 0)`` that leans the vertical
        toward ``A`` (Rodrigues' formula, exact): up ``sin m cos t - cos m sin t cos(h - A)``
        (:meth:`elevation_deg`), north ``cos m cos h cos t + cos A sin m sin t - sin A cos m
        sin(h - A) (1 - cos t)``."""
        tr = self.truth
        h = (tr.heading_of_zero_deg + stage_angle_deg) * RAD_PER_DEG
        az = tr.stage_tilt_azimuth_deg * RAD_PER_DEG
        m, t = tr.mount_elevation_deg * RAD_PER_DEG, tr.stage_tilt_deg * RAD_PER_DEG
        cm, sm, ct, st = math.cos(m), math.sin(m), math.cos(t), math.sin(t)
        up = sm * ct - st * cm * xp.cos(h - az)
        north = cm * xp.cos(h) * ct + math.cos(az) * sm * st - math.sin(az) * cm * xp.sin(h - az) * (1.0 - ct)
        return north, up

    def input_rate_deg_s(self, stage_angle_deg, stage_rate_deg_s, cross_axis: float, g_sens: float):
        """True rate about the sensing axis (deg/s) plus the g-sensitivity term.

        The Earth's rotation along the axis (eq. 2a, with the vertical Earth rate picked up
        through the axis' elevation: the axis' north and up components, :meth:`_axis_north_up`), the stage
        rotation seen through the gyro's cross-axis sensitivity and the axis' elevation above the
        stage's own plane, and ``g_sens`` times the specific force along the axis (``+g sin(e)``:
        what an accelerometer along the sensing axis reads, :mod:`gyrocompass.core.physics.tilt`).
        Floats in, a float out (a dwell of the dwell-mean simulator); arrays otherwise.

        The stage turns the sensor about the stage's axis ``a``: a clockwise rate ``omega`` (seen
        from above) is the angular velocity ``-omega a``, of which the gyro sees ``-omega (a . u)``,
        ``u`` the sensing axis; ``a . u`` is ``sin`` of the mount's elevation above the stage's
        plane, the same at every stage angle, whatever the stage axis' tilt from the vertical (the
        tilt moves the axis' elevation above the horizontal, not its angle to the stage axis).
        """
        tr = self.truth
        scalar = isinstance(stage_angle_deg, float) and isinstance(stage_rate_deg_s, float)
        xp = math if scalar else np
        if not scalar:
            stage_angle_deg, stage_rate_deg_s = np.asarray(stage_angle_deg), np.asarray(stage_rate_deg_s)
        north, up = self._axis_north_up(stage_angle_deg, xp)
        lat = tr.latitude_deg * RAD_PER_DEG
        earth = DEG_PER_RAD * EARTH_RATE_RAD_S * (math.cos(lat) * north + math.sin(lat) * up)
        sin_e = up
        # a clockwise turn (seen from above) is a rotation about -a; the cross-axis sensitivity
        # is the share of the stage's (clockwise) rate the gyro reads beside that
        slew = stage_rate_deg_s * (cross_axis - math.sin(tr.mount_elevation_deg * RAD_PER_DEG))
        gterm = g_sens * self.environment.gravity_g * sin_e
        return earth + slew + gterm
