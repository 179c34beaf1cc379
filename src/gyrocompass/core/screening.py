"""Screening a rate record for contaminated samples (spikes) before Allan analysis.

A spike is a sample that stands far off the line through its two neighbours.  For any smooth
signal plus white noise of deviation ``s``, the residual ``e_i = y_i - (y_{i-1} + y_{i+1}) / 2``
has deviation ``s sqrt(3/2)``, whatever the bias, drift or Earth rate.  ``s`` is estimated
robustly (median absolute deviation of the first differences, which is insensitive to a few
percent of spikes), and a sample is flagged when ``|e_i|`` exceeds ``threshold`` such deviations.
With the default threshold of 8, Gaussian noise gives a false alarm about once in 10^15 samples,
so any flag on a clean record is news.

Flagged samples are reported, never removed: Allan analysis needs uniform samples and silently
editing a record would hide the problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gyrocompass.core.sources import RateSource

#: Gaussian MAD to standard deviation.
MAD_TO_SD = 1.482602218505602
DEFAULT_THRESHOLD = 8.0
_SCALE_SAMPLES = 1 << 20
_KEEP_INDICES = 20


@dataclass(frozen=True)
class OutlierReport:
    """Spikes found in a record; ``count`` counts spikes (peaks of the residual), not samples."""

    count: int
    n_samples: int
    threshold: float
    noise_sd: float
    max_score: float
    first_indices: list[int] = field(default_factory=list)

    @property
    def fraction(self) -> float:
        """Flagged samples as a fraction of all."""
        return self.count / self.n_samples if self.n_samples else 0.0

    @property
    def flagged(self) -> bool:
        """Whether any sample was flagged."""
        return self.count > 0

    def as_dict(self) -> dict:
        """The report as plain JSON values."""
        return {
            "flagged": self.flagged,
            "count": self.count,
            "fraction": self.fraction,
            "threshold_sd": self.threshold,
            "noise_sd": self.noise_sd,
            "max_score_sd": self.max_score,
            "first_indices": self.first_indices,
        }


def _robust_noise_sd(source: RateSource) -> float:
    n = source.n_samples
    # Up to 16 evenly spread blocks, about 2^20 samples in all.
    blocks = min(16, max(1, n // 4096))
    size = min(n, _SCALE_SAMPLES // blocks)
    parts = []
    for b in range(blocks):
        start = (n - size) * b // max(1, blocks - 1) if blocks > 1 else 0
        parts.append(np.diff(np.asarray(source.read(start, start + size), dtype=float)))
    dy = np.concatenate(parts)
    mad = float(np.median(np.abs(dy - np.median(dy))))
    sd = MAD_TO_SD * mad / math.sqrt(2.0)
    if sd == 0.0:
        # Heavily quantised records can have MAD 0: fall back on the mean absolute difference.
        sd = float(np.mean(np.abs(dy))) * math.sqrt(math.pi) / 2.0
    return sd


def screen_outliers(
    source: RateSource, *, threshold: float = DEFAULT_THRESHOLD, chunk: int = 1 << 20
) -> OutlierReport:
    """Find spikes in a record (see the module notes).

    Parameters
    ----------
    source : RateSource
        The samples, any unit.
    threshold : float
        Flag residuals beyond this many noise deviations.

    Returns
    -------
    OutlierReport
    """
    n = int(source.n_samples)
    if n < 3:
        return OutlierReport(0, n, threshold, math.nan, 0.0)
    sd = _robust_noise_sd(source)
    if sd == 0.0:
        return OutlierReport(0, n, threshold, 0.0, 0.0)
    limit = threshold * sd * math.sqrt(1.5)
    count = 0
    max_score = 0.0
    first: list[int] = []
    for start in range(1, n - 1, chunk):
        stop = min(start + chunk, n - 1)
        lo = max(0, start - 2)
        y = np.asarray(source.read(lo, min(n, stop + 2)), dtype=float)
        # residuals at positions lo+1 .. ; pad the ends so each position has two neighbours
        e = np.abs(y[1:-1] - 0.5 * (y[:-2] + y[2:]))
        pos0 = lo + 1
        ep = np.concatenate(([0.0], e, [0.0]))
        # a spike at i also lifts its neighbours' residuals to half its own: count only the peak
        peak = (ep[1:-1] > limit) & (ep[1:-1] >= ep[:-2]) & (ep[1:-1] >= ep[2:])
        idx = np.flatnonzero(peak) + pos0
        idx = idx[(idx >= start) & (idx < stop)]
        if idx.size:
            count += int(idx.size)
            if len(first) < _KEEP_INDICES:
                first.extend(int(i) for i in idx[: _KEEP_INDICES - len(first)])
        inner = e[start - pos0 : stop - pos0]
        if inner.size:
            max_score = max(max_score, float(inner.max()) / (sd * math.sqrt(1.5)))
    return OutlierReport(count, n, float(threshold), sd, max_score, first)
