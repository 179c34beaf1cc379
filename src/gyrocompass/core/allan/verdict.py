"""Can this gyro find north here?  Section 3.1 of Iozan et al. 2012.

A leveled gyro sees the horizontal Earth rate ``A = Omega_e cos(lat)`` (eq. 2).  Differencing a
reversal pair of dwells ``T`` (eq. 3) leaves an error of about the Allan deviation at ``T``, so
after ``K`` pairs the two-position heading error near east-west is about

``sigma_psi ~ sigma_A(T) / (A sqrt(2 K))`` (rad; eq. (8) with ``sin psi = 1``).

The requirement: the Allan floor lies well below ``A``, at most a fifth of it, so that one
reversal pair at the best dwell already gives a 1-sigma heading error under about 8 deg and a few
hours of pairs reach the few-degree level the paper reports.  The tau at which the deviation
falls to a tenth of ``A`` (the paper's yardstick in section 3.1) is reported too.

Three outcomes, from the curve's lowest point and its confidence interval:

- ``can``: the interval's upper end at the lowest point is at most a fifth of ``A`` (the floor
  can only lie lower);
- ``cannot``: the curve has turned up (its floor is inside the record) and the interval's lower
  end there is above a fifth of ``A``;
- ``inconclusive``: otherwise.  While the curve still falls at the longest tau (its last
  log-log slope steeper than -0.1, :data:`FALLING_SLOPE`) the floor is not
  known (the minimum is only an upper bound); the record length that would decide is the one
  whose longest tau reaches where the interval's upper end, falling with the curve at its last
  slope, meets a fifth of ``A``.  Where the floor is inside the record but its interval straddles the line, the record
  that would shrink the interval (as ``1 / sqrt(length)``) to the distance is given.

Only ``can`` comes with a heading accuracy: the others have none to give.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from gyrocompass.core.conventions import DEG_PER_RAD, SECONDS_PER_HOUR
from gyrocompass.core.physics.earth import horizontal_earth_rate_deg_s

#: The floor must be at most this fraction of the observable Earth rate.
FLOOR_FRACTION_REQUIRED = 0.2
DEFAULT_DURATION_S = 8.0 * SECONDS_PER_HOUR
#: A curve whose last log-log slope is steeper than minus this is still falling.
FALLING_SLOPE = 0.1


@dataclass(frozen=True)
class Verdict:
    """Gyrocompassing verdict for one sensor at one latitude."""

    can_gyrocompass: bool
    status: str
    latitude_deg: float
    observable_rate_deg_s: float
    floor_deg_s: float
    floor_tau_s: float
    floor_fraction: float
    tenth_tau_s: float | None
    dwell_s: float
    duration_s: float
    reversal_pairs: int
    heading_two_sigma_deg: float | None
    record_needed_s: float | None
    reason: str

    def as_dict(self) -> dict:
        """The verdict as plain JSON values."""
        return asdict(self)


def gyrocompass_verdict(
    taus_s, dev_deg_s, *, latitude_deg: float, duration_s: float = DEFAULT_DURATION_S,
    ci_low_deg_s=None, ci_high_deg_s=None, record_s: float | None = None,
) -> Verdict:
    """Verdict from an Allan deviation in deg/s.

    Parameters
    ----------
    taus_s, dev_deg_s : array
        Allan deviation curve (NaN entries ignored), s and deg/s.
    latitude_deg : float
        Site latitude, deg, in (-90, 90).
    duration_s : float
        Time budget for the accuracy estimate, s (8 h by default, as in the paper's fig. 7).
    ci_low_deg_s, ci_high_deg_s : array, optional
        The curve's confidence interval; without it the point values decide.
    record_s : float, optional
        The record's length, s: for the record length that would decide an inconclusive case.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s={duration_s} must be > 0 s")
    a = horizontal_earth_rate_deg_s(latitude_deg)
    taus = np.asarray(taus_s, float)
    dev = np.asarray(dev_deg_s, float)
    lo = dev if ci_low_deg_s is None else np.asarray(ci_low_deg_s, float)
    hi = dev if ci_high_deg_s is None else np.asarray(ci_high_deg_s, float)
    ok = np.isfinite(dev) & (dev > 0)
    taus, dev, lo, hi = taus[ok], dev[ok], lo[ok], hi[ok]
    if taus.size == 0:
        raise ValueError("the Allan deviation has no finite value")
    i = int(np.argmin(dev))
    floor, t_floor = float(dev[i]), float(taus[i])
    lo_i = float(lo[i]) if math.isfinite(lo[i]) else floor
    hi_i = float(hi[i]) if math.isfinite(hi[i]) else floor
    # still falling: the lowest point is the last and the curve there falls by more than a tenth
    # of a decade per decade (a curve flattening onto its floor counts as having reached it)
    slope = math.log(dev[-1] / dev[-2]) / math.log(taus[-1] / taus[-2]) if taus.size > 1 else 0.0
    falling = i == taus.size - 1 and slope < -FALLING_SLOPE
    below = np.flatnonzero(dev <= a / 10.0)
    tenth = float(taus[below[0]]) if below.size else None
    pairs = max(1, int(duration_s // (2.0 * t_floor)))
    frac = floor / a
    line = FLOOR_FRACTION_REQUIRED * a
    need = None
    where = f"Allan {'minimum' if falling else 'floor'} {floor:.3g} deg/s at tau {t_floor:g} s is {100 * frac:.1f} % of the observable Earth rate {a:.4g} deg/s"
    if hi_i <= line:
        status = "can"
        reason = where
    elif not falling and lo_i > line:
        status = "cannot"
        reason = f"{where}; gyrocompassing needs at most {100 * FLOOR_FRACTION_REQUIRED:.0f} %"
    else:
        status = "inconclusive"
        if falling:
            if record_s is not None:
                # a record f times longer ends at a tau f times longer, where the falling curve
                # and (for the same few degrees of freedom there) its interval's upper end lie
                # f^slope times lower: f is where that upper end meets the line
                need = float(record_s * max(1.0, (line / hi_i) ** (1.0 / slope)))
            reason = (f"{where}, and the curve still falls at the longest tau: its floor, which must be at most "
                      f"{100 * FLOOR_FRACTION_REQUIRED:.0f} %, is not in the record (the minimum is an upper bound)")
        else:
            half = max(hi_i / floor - 1.0, 1.0 - lo_i / floor)
            gap = abs(floor - line) / floor
            if record_s is not None and gap > 0:
                need = float(record_s * (half / gap) ** 2)
            reason = (f"{where}, and its interval [{lo_i:.3g}, {hi_i:.3g}] deg/s holds the "
                      f"{100 * FLOOR_FRACTION_REQUIRED:.0f} % line")
    two_sigma = 2.0 * DEG_PER_RAD * floor / (a * math.sqrt(2.0 * pairs)) if status == "can" else None
    return Verdict(
        can_gyrocompass=status == "can",
        status=status,
        latitude_deg=float(latitude_deg),
        observable_rate_deg_s=a,
        floor_deg_s=floor,
        floor_tau_s=t_floor,
        floor_fraction=frac,
        tenth_tau_s=tenth,
        dwell_s=t_floor,
        duration_s=float(duration_s),
        reversal_pairs=pairs,
        heading_two_sigma_deg=two_sigma,
        record_needed_s=need,
        reason=reason,
    )
