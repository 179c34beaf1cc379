"""Can this gyro find north here?  Section 3.1 of Iozan et al. 2012.

A leveled gyro sees the horizontal Earth rate ``A = Omega_e cos(lat)`` (eq. 2).  Differencing a
reversal pair of dwells ``T`` (eq. 3) leaves an error of about the Allan deviation at ``T``, so
after ``K`` pairs the two-position heading error near east-west is about

``sigma_psi ~ sigma_A(T) / (A sqrt(2 K))`` (rad; eq. (8) with ``sin psi = 1``).

The verdict is positive when the Allan floor lies well below ``A``: at most a fifth of it, so
that one reversal pair at the best dwell already gives a 1-sigma heading error under about 8 deg
and a few hours of pairs reach the few-degree level the paper reports.  The tau at which the
deviation falls to a tenth of ``A`` (the paper's yardstick in section 3.1) is reported too.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from gyrocompass.core.conventions import DEG_PER_RAD, SECONDS_PER_HOUR
from gyrocompass.core.earth import horizontal_earth_rate_deg_s

#: The floor must be at most this fraction of the observable Earth rate.
FLOOR_FRACTION_REQUIRED = 0.2
DEFAULT_DURATION_S = 8.0 * SECONDS_PER_HOUR


@dataclass(frozen=True)
class Verdict:
    """Gyrocompassing verdict for one sensor at one latitude."""

    can_gyrocompass: bool
    latitude_deg: float
    observable_rate_deg_s: float
    floor_deg_s: float
    floor_tau_s: float
    floor_fraction: float
    tenth_tau_s: float | None
    dwell_s: float
    duration_s: float
    reversal_pairs: int
    heading_sigma_deg: float
    reason: str

    def as_dict(self) -> dict:
        """The verdict as plain JSON values."""
        return asdict(self)


def gyrocompass_verdict(
    taus_s, dev_deg_s, *, latitude_deg: float, duration_s: float = DEFAULT_DURATION_S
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
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s={duration_s} must be > 0 s")
    a = horizontal_earth_rate_deg_s(latitude_deg)
    taus = np.asarray(taus_s, float)
    dev = np.asarray(dev_deg_s, float)
    ok = np.isfinite(dev) & (dev > 0)
    taus, dev = taus[ok], dev[ok]
    if taus.size == 0:
        raise ValueError("the Allan deviation has no finite value")
    i = int(np.argmin(dev))
    floor, t_floor = float(dev[i]), float(taus[i])
    below = np.flatnonzero(dev <= a / 10.0)
    tenth = float(taus[below[0]]) if below.size else None
    pairs = max(1, int(duration_s // (2.0 * t_floor)))
    sigma_deg = DEG_PER_RAD * floor / (a * math.sqrt(2.0 * pairs))
    frac = floor / a
    ok_verdict = frac <= FLOOR_FRACTION_REQUIRED
    if ok_verdict:
        reason = (
            f"Allan floor {floor:.3g} deg/s at tau {t_floor:g} s is {100 * frac:.1f} % of the observable "
            f"Earth rate {a:.4g} deg/s"
        )
    else:
        reason = (
            f"Allan floor {floor:.3g} deg/s at tau {t_floor:g} s is {100 * frac:.0f} % of the observable "
            f"Earth rate {a:.4g} deg/s; gyrocompassing needs at most {100 * FLOOR_FRACTION_REQUIRED:.0f} %"
        )
    return Verdict(
        can_gyrocompass=bool(ok_verdict),
        latitude_deg=float(latitude_deg),
        observable_rate_deg_s=a,
        floor_deg_s=floor,
        floor_tau_s=t_floor,
        floor_fraction=frac,
        tenth_tau_s=tenth,
        dwell_s=t_floor,
        duration_s=float(duration_s),
        reversal_pairs=pairs,
        heading_sigma_deg=sigma_deg,
        reason=reason,
    )
