"""Dwell summaries and the two-position difference (eq. (3) of Iozan et al. 2012).

Units inside the estimation core: radians and rad/s.  A dwell summary stores what the rig
measured in its own units (deg/s at the device edge); :func:`difference_pair` converts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyrocompass.core.conventions import RAD_PER_DEG
from gyrocompass.core.physics.earth import differenced_rate_rad_s
from gyrocompass.core.errors import MeasurementError
from gyrocompass.core.records.samples import CHANNEL_RATE, CHANNEL_TEMPERATURE, CHANNELS_ACCEL, PHASE_DWELL


@dataclass(frozen=True)
class Dwell:
    """One dwell: the stage held at ``stage_angle_deg`` while the gyro was averaged.

    ``rate_deg_s`` and ``temperature_c`` are the means over the kept samples (after the
    settling time was discarded), ``n`` and ``n_temperature`` their counts.  Where the rig has an
    accelerometer, ``accel_x_g``, ``accel_y_g`` and ``accel_z_g`` are its mean readings over the
    dwell (x along the sensing axis, y to its left, z up; NaN without one): the tilt of the
    rotation axis comes from them (:mod:`gyrocompass.core.physics.tilt`).
    """

    t_start_s: float
    t_end_s: float
    stage_angle_deg: float
    rate_deg_s: float
    temperature_c: float
    n: int
    n_temperature: int
    n_flagged: int = 0
    accel_x_g: float = math.nan
    accel_y_g: float = math.nan
    accel_z_g: float = math.nan

    @property
    def has_accel(self) -> bool:
        """Whether the dwell carries the accelerometer's means."""
        return math.isfinite(self.accel_x_g) and math.isfinite(self.accel_y_g)

    def as_dict(self) -> dict:
        """The fields as a plain dict (the accelerometer's only where there are)."""
        out = {"t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "stage_angle_deg": self.stage_angle_deg,
               "rate_deg_s": self.rate_deg_s, "temperature_c": self.temperature_c, "n": self.n,
               "n_temperature": self.n_temperature, "n_flagged": self.n_flagged}
        if self.has_accel:
            out.update(accel_x_g=self.accel_x_g, accel_y_g=self.accel_y_g, accel_z_g=self.accel_z_g)
        return out

    @staticmethod
    def from_dict(d: dict) -> Dwell:
        """The dwell :meth:`as_dict` wrote (extra keys ignored); ValueError when malformed."""
        try:
            return Dwell(float(d["t_start_s"]), float(d["t_end_s"]), float(d["stage_angle_deg"]), float(d["rate_deg_s"]),
                         float(d["temperature_c"]), int(d["n"]), int(d["n_temperature"]), int(d.get("n_flagged", 0)),
                         float(d.get("accel_x_g", math.nan)), float(d.get("accel_y_g", math.nan)),
                         float(d.get("accel_z_g", math.nan)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"malformed dwell ({exc})") from None

    def with_accel(self, accel_g: tuple[float, float, float] | None) -> Dwell:
        """This dwell with the accelerometer's means (unchanged for None)."""
        if accel_g is None:
            return self
        return Dwell(self.t_start_s, self.t_end_s, self.stage_angle_deg, self.rate_deg_s, self.temperature_c, self.n,
                     self.n_temperature, self.n_flagged, float(accel_g[0]), float(accel_g[1]), float(accel_g[2]))

    def with_rate(self, rate_deg_s: float) -> Dwell:
        """This dwell with another mean rate (a correction), deg/s."""
        return Dwell(self.t_start_s, self.t_end_s, self.stage_angle_deg, float(rate_deg_s), self.temperature_c, self.n,
                     self.n_temperature, self.n_flagged, self.accel_x_g, self.accel_y_g, self.accel_z_g)


#: A dwell with more of its samples flagged than this is refused: the rest would not be the
#: gyro's mean (a clipped stream keeps only its middle).
MAX_FLAGGED_FRACTION = 0.01


def summarize_dwell(time_s, rate_deg_s, flags, temp_time_s, temperature_c, *, stage_angle_deg: float) -> Dwell:
    """The dwell summary of its samples: the one place a dwell mean is computed.

    The live experiment and the replay of a session both call it on the same arrays (the
    samples of the dwell as recorded), so both get the same means to the last bit.

    Parameters
    ----------
    time_s, rate_deg_s : array, shape (n,)
        The dwell's rate samples (s, deg/s), in time order.
    flags : array of int, shape (n,)
        Their flags; flagged samples (a sensor fault, saturation) are counted and left out.
    temp_time_s, temperature_c : array, shape (m,)
        The temperature readings taken during the dwell (s, degC).
    stage_angle_deg : float
        The stage angle (read back) during the dwell.

    Raises
    ------
    MeasurementError
        If the dwell has no unflagged sample, or more than :data:`MAX_FLAGGED_FRACTION` flagged.
    """
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(rate_deg_s, dtype=float)
    good = np.asarray(flags) == 0
    n_good = int(np.count_nonzero(good))
    if n_good == 0:
        why = "every sample is flagged (saturated or faulty)" if y.size else "it received no gyro samples"
        raise MeasurementError(f"the dwell at {stage_angle_deg:g} deg has no usable sample: {why}")
    if y.size - n_good > MAX_FLAGGED_FRACTION * y.size:
        # what survives a clipped or failing stream is not the gyro's mean
        raise MeasurementError(f"the dwell at {stage_angle_deg:g} deg has {y.size - n_good} of {y.size} samples flagged "
                               f"(saturated or faulty), more than {100 * MAX_FLAGGED_FRACTION:g} %: check the sensor's "
                               "range and its connection")
    mean = float(np.mean(y if n_good == y.size else y[good]))
    temps = np.asarray(temperature_c, dtype=float)
    return Dwell(float(t[0]), float(t[-1]), float(stage_angle_deg), mean,
                 float(np.mean(temps)) if temps.size else math.nan, n_good, int(temps.size), int(y.size - n_good))


@dataclass(frozen=True)
class DifferencedRate:
    """Eq. (3): ``delta_omega = (omega_plus - omega_minus) / 2 = A cos(psi) + delta_b``.

    ``stage_angle_rad`` is the stage angle of the omega_plus dwell; ``delta_temp_c`` is half the
    difference of the dwells' mean temperatures, ``(T_plus - T_minus) / 2``, the observation the
    paper's EKF pairs with it (eq. 6).  ``plus`` and ``minus`` are the two dwells themselves, for
    estimators that use the dwell means rather than their difference.
    """

    t_s: float
    stage_angle_rad: float
    delta_omega_rad_s: float
    delta_temp_c: float
    n_plus: int
    n_minus: int
    n_temperature: int
    plus: Dwell | None = None
    minus: Dwell | None = None


def difference_pair(plus: Dwell, minus: Dwell) -> DifferencedRate:
    """Difference a reversal pair (the second dwell 180 deg from the first), eq. (3).

    Raises
    ------
    ValueError
        If the two dwells are not 180 deg apart (within 1 deg), or a mean is not finite.
    """
    sep = (minus.stage_angle_deg - plus.stage_angle_deg) % 360.0
    if abs(sep - 180.0) > 1.0:
        raise ValueError(
            f"a reversal pair needs dwells 180 deg apart; got stage angles {plus.stage_angle_deg:g} and "
            f"{minus.stage_angle_deg:g} deg"
        )
    for d in (plus, minus):
        if not math.isfinite(d.rate_deg_s):
            raise ValueError(f"dwell at t={d.t_start_s:g} s has a non-finite mean rate")
    dt = 0.5 * (plus.temperature_c - minus.temperature_c)
    return DifferencedRate(
        t_s=minus.t_end_s,
        stage_angle_rad=plus.stage_angle_deg * RAD_PER_DEG,
        delta_omega_rad_s=float(differenced_rate_rad_s(plus.rate_deg_s * RAD_PER_DEG, minus.rate_deg_s * RAD_PER_DEG)),
        delta_temp_c=dt if math.isfinite(dt) else math.nan,
        n_plus=plus.n,
        n_minus=minus.n,
        n_temperature=min(plus.n_temperature, minus.n_temperature),
        plus=plus,
        minus=minus,
    )


def dwell_from_rows(rows: dict[str, np.ndarray], *, stage_angle_deg: float, skip_s: float = 0.0) -> Dwell:
    """The dwell summary of a step's rows (those in phase dwell), as live and as replayed.

    Parameters
    ----------
    rows : dict of str to ndarray
        Columns ``time_s``, ``rate_deg_s``, ``temperature_c``, ``phase``, ``channel``, ``flags``,
        and ``accel_g`` where the accelerometer was recorded (its means then join the dwell's).
    stage_angle_deg : float
        The stage angle during the dwell.
    skip_s : float
        Leave out this much more of the dwell's start (a replay's extra settling), s.
    """
    dwelling = rows["phase"] == PHASE_DWELL
    channel = rows["channel"]
    rate = dwelling & (channel == CHANNEL_RATE)
    temp = dwelling & (channel == CHANNEL_TEMPERATURE)
    kept = dwelling
    if skip_s > 0 and np.any(rate):
        t0 = float(rows["time_s"][rate][0]) + skip_s - 1e-9
        kept = dwelling & (rows["time_s"] >= t0)
        rate &= kept
        temp &= kept
    d = summarize_dwell(rows["time_s"][rate], rows["rate_deg_s"][rate], rows["flags"][rate],
                        rows["time_s"][temp], rows["temperature_c"][temp], stage_angle_deg=stage_angle_deg)
    if "accel_g" in rows:
        axes = [rows["accel_g"][kept & (channel == c)] for c in CHANNELS_ACCEL]
        if all(a.size for a in axes):
            d = d.with_accel((float(np.mean(axes[0])), float(np.mean(axes[1])), float(np.mean(axes[2]))))
    return d
