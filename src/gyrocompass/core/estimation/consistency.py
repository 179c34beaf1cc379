"""Is a running filter consistent with its own covariance?  The innovation test.

A consistent Kalman filter's normalised innovations squared (NIS, ``y^T S^-1 y`` per update) are
chi-square distributed with as many degrees of freedom as the update has measurements, and
independent from update to update; the sum over ``n`` updates is then chi-square with ``n dof``
degrees of freedom.  A mean far above that band says the filter's state or covariance is wrong
-- for the seeking EKF typically a stated prior in the wrong quadrant (east taken for west),
which no later pair corrects in time because the covariance has already collapsed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special


@dataclass(frozen=True)
class NisTest:
    """Result of :func:`nis_test`: the mean NIS over the window, its chi-square bound, the updates used and whether the mean lies within the bound."""
    mean_nis: float
    bound: float
    n_updates: int
    consistent: bool


def nis_test(nis, dof: int, *, tail: float = 0.999, window: str = "second-half", min_updates: int = 5) -> NisTest | None:
    """One-sided test of the mean NIS over the later updates (the first ones carry the start).

    ``window="second-half"`` uses the later half of the updates; ``"all"`` every one.  Returns
    None with fewer than ``min_updates`` updates in the window.
    """
    x = np.asarray(nis, dtype=float)
    x = x[np.isfinite(x)]
    if window == "second-half":
        x = x[x.size // 2 :]
    elif window != "all":
        raise ValueError(f"window={window!r}: use 'second-half' or 'all'")
    if x.size < min_updates:
        return None
    if dof < 1:
        raise ValueError(f"dof={dof} must be >= 1")
    bound = float(special.chdtri(dof * x.size, 1.0 - tail) / x.size)  # the chi-square quantile at ``tail``
    mean = float(x.mean())
    return NisTest(mean, bound, int(x.size), mean <= bound)
