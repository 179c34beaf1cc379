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

The same pass finds a stuck channel: runs of at least :data:`STUCK_RUN` identical samples (a
gyro whose output stopped changing, a saturated or disconnected channel, or a resolution so
coarse that the noise never moves the last bit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from gyrocompass.core.records.sources import RateSource

#: Gaussian MAD to standard deviation.
MAD_TO_SD = 1.482602218505602
DEFAULT_THRESHOLD = 8.0
_SCALE_SAMPLES = 1 << 20
_KEEP_INDICES = 20
#: Runs of at least this many identical samples count as stuck.
STUCK_RUN = 1000


@dataclass(frozen=True)
class OutlierReport:
    """Spikes found in a record; ``count`` counts spikes (peaks of the residual), not samples."""

    count: int
    n_samples: int
    threshold: float
    noise_sd: float
    max_score: float
    first_indices: list[int] = field(default_factory=list)
    stuck_samples: int = 0
    longest_run: int = 0
    longest_run_start: int = 0

    @property
    def constant(self) -> bool:
        """Whether every sample has the same value."""
        return self.n_samples > 0 and self.longest_run >= self.n_samples

    @property
    def stuck_fraction(self) -> float:
        """Samples in runs of :data:`STUCK_RUN` or more identical values, as a fraction of all."""
        return self.stuck_samples / self.n_samples if self.n_samples else 0.0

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
            "stuck_samples": self.stuck_samples,
            "stuck_fraction": self.stuck_fraction,
            "longest_identical_run": self.longest_run,
            "longest_identical_run_start": self.longest_run_start,
        }


def screening_noise_sd(source: RateSource) -> float:
    """The noise deviation the screening tests residuals against (module notes): the median
    absolute deviation of first differences from up to 16 blocks spread over the record, about
    2^20 samples in all; NaN for fewer than 3 samples.  A caller may take it ahead of the
    screening, beside other work (:class:`OutlierScreen`'s ``noise_sd``)."""
    if int(source.n_samples) < 3:
        return math.nan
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
    """Find spikes in a record (see the module notes), reading it chunk by chunk.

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
    screen = OutlierScreen(source, threshold=threshold)
    n = int(source.n_samples)
    for start in range(0, n, chunk):
        screen.feed(np.asarray(source.read(start, min(n, start + chunk)), dtype=float), start)
    return screen.report()


class OutlierScreen:
    """The screening of :func:`screen_outliers`, fed the record's chunks in order by whoever
    reads them (the Allan analysis' pass), so that the record is read once.

    The noise deviation is estimated up front from blocks spread over the record; then every
    sample is fed once, in order, in chunks of any size.
    """

    def __init__(self, source: RateSource, *, threshold: float = DEFAULT_THRESHOLD, noise_sd: float | None = None) -> None:
        self.n = int(source.n_samples)
        self.threshold = float(threshold)
        self.sd = screening_noise_sd(source) if noise_sd is None else float(noise_sd)
        self.limit = self.threshold * self.sd * math.sqrt(1.5) if self.sd > 0 else None
        self.runs = _Runs()
        self.carry = np.empty(0)
        self.next_p = 1  # the next position whose peak test is due
        self.count = 0
        self.max_r = 0.0  # the largest residual so far
        self.first: list[int] = []

    @property
    def max_score(self) -> float:
        """The largest residual so far, in noise deviations of a residual."""
        return self.max_r / (self.sd * math.sqrt(1.5)) if self.limit is not None else 0.0

    def _pass(self, w: np.ndarray, w_start: int, lo: int, hi: int) -> None:
        """Peak tests of positions ``lo .. hi`` (inclusive), ``w`` the samples from ``w_start``."""
        if hi < lo or self.limit is None:
            return
        a, b = lo - w_start, hi - w_start
        # most chunks of a record hold no spike and not its largest residual: a vectorised count
        # says so, and the exact loop runs only where it may find either (the count's rounding,
        # a few ulps, is well inside the margin)
        if _residuals_above(w, a, b, (1.0 - 1e-9) * min(float(self.limit), self.max_r)) == 0:
            return
        room = np.empty(max(0, _KEEP_INDICES - len(self.first)), dtype=np.int64)
        count, max_r, kept = _spike_pass(w, a, b, float(self.limit), room)
        self.count += int(count)
        self.first.extend(int(i) + w_start for i in room[:kept])
        self.max_r = max(self.max_r, float(max_r))

    def feed(self, y: np.ndarray, offset: int) -> None:
        """The next chunk, which starts at sample ``offset``."""
        y = np.ascontiguousarray(y, dtype=float)  # (the compiled passes take one layout)
        self.runs.feed(y, offset)
        if self.limit is None or y.size == 0:
            return
        hi = offset + y.size - 3  # its right neighbour's residual needs the chunk's last sample
        if self.carry.size and y.size > 8:
            # the positions whose test needs the samples before the chunk, on a window of their
            # own; the rest on the chunk itself (a peak test at p reads p - 2 .. p + 2)
            head = np.concatenate((self.carry, y[:4]))
            self._pass(head, offset - self.carry.size, self.next_p, offset + 1)
            self.next_p = max(self.next_p, offset + 2)
            self._pass(y, offset, self.next_p, hi)
        else:
            w = np.concatenate((self.carry, y)) if self.carry.size else y
            self._pass(w, offset - self.carry.size, self.next_p, hi)
        self.next_p = max(self.next_p, hi + 1)
        self.carry = (np.concatenate((self.carry, y)) if y.size < 4 else y)[-4:].copy()

    def report(self) -> OutlierReport:
        """The report, once every sample was fed."""
        stuck = self.runs.report()
        if self.n < 3:
            return OutlierReport(0, self.n, self.threshold, math.nan, 0.0, **stuck)
        if self.limit is None:
            return OutlierReport(0, self.n, self.threshold, 0.0, 0.0, **stuck)
        # the positions left: next_p .. n - 2 (position n - 1 has no residual: zero)
        self._pass(self.carry, self.n - self.carry.size, self.next_p, self.n - 2)
        return OutlierReport(self.count, self.n, self.threshold, self.sd, self.max_score, self.first, **stuck)


@njit(cache=True, nogil=True, fastmath={"reassoc", "nsz", "arcp", "contract"})
def _count_above(left, mid, right, lim2):
    count = 0
    for t in range(mid.size):
        d = mid[t] - 0.5 * (left[t] + right[t])
        count += d * d > lim2
    return count


@njit(cache=True, nogil=True)
def _residuals_above(w, lo, hi, limit):
    """How many residuals ``|w[q] - (w[q-1] + w[q+1]) / 2|`` over local positions lo .. hi exceed
    ``limit`` (those at w's ends are zero), each to within a few ulps: vectorised (a NaN
    residual counts as none, as the exact pass leaves it out too).  The loop runs over three
    slices of ``w`` with one index from zero: indexing ``w[q - 1]`` itself made numba check for
    a negative index at every sample, which kept it from vectorising (1.2-2.3 ns a sample
    against 0.18 on this machine; most of the screening's cost)."""
    first = max(lo, 1)
    last = min(hi, w.size - 2)
    if last < first:
        return 0
    return _count_above(w[first - 1 : last], w[first : last + 1], w[first + 1 : last + 2], limit * limit)


@njit(cache=True)
def _spike_pass(w, lo, hi, limit, room):
    """Over local positions lo .. hi of w: residuals |w[q] - (w[q-1] + w[q+1]) / 2| (zero at
    w's two ends, which are the record's ends whenever they are asked for), the peaks above
    limit (a position at least its neighbours'), their first indices into room, the largest."""
    last = w.size - 1

    def res(q):
        if q <= 0 or q >= last:
            return 0.0
        return abs(w[q] - 0.5 * (w[q - 1] + w[q + 1]))

    count = 0
    kept = 0
    max_r = 0.0
    for p in range(lo, hi + 1):
        r = res(p)
        if r > max_r:
            max_r = r
        if r > limit and r >= res(p - 1) and r >= res(p + 1):
            if kept < room.size:
                room[kept] = p
                kept += 1
            count += 1
    return count, max_r, kept


class _Runs:
    """Runs of identical samples across chunks: the longest, and the samples in long ones."""

    def __init__(self) -> None:
        self.value = math.nan
        self.length = 0
        self.start = 0
        self.longest = 0
        self.longest_start = 0
        self.stuck = 0

    def _end(self) -> None:
        if self.length > self.longest:
            self.longest, self.longest_start = self.length, self.start
        if self.length >= STUCK_RUN:
            self.stuck += self.length

    def feed(self, y: np.ndarray, offset: int) -> None:
        n = y.size
        if n == 0:
            return
        if y[0] == self.value:
            self.length += 1
        else:
            self._end()
            self.value, self.length, self.start = float(y[0]), 1, offset
        if n == 1:
            return
        # the work goes with the number of repeated samples, not of samples: a noisy record has
        # almost none, and a chunk of it costs one comparison.  A stretch of consecutive repeats
        # firsts[k] .. lasts[k] (sample i + 1 equals sample i) is a run of samples firsts[k] ..
        # lasts[k] + 1; every other sample is a run of one.
        eq = np.flatnonzero(y[1:] == y[:-1])
        breaks = np.flatnonzero(np.diff(eq) != 1)
        firsts = np.concatenate((eq[:1], eq[breaks + 1]))
        lasts = np.concatenate((eq[breaks], eq[-1:]))
        cur_end = 0  # the last sample of the run that sample 0 belongs to
        if firsts.size and firsts[0] == 0:
            self.length += int(lasts[0]) + 1
            cur_end = int(lasts[0]) + 1
            firsts, lasts = firsts[1:], lasts[1:]
        if cur_end == n - 1:
            return  # that run goes on to the chunk's end
        self._end()
        open_end = lasts.size > 0 and int(lasts[-1]) + 1 == n - 1
        done = slice(0, lasts.size - 1) if open_end else slice(0, lasts.size)
        lengths = lasts[done] - firsts[done] + 2
        if lengths.size:
            k = int(np.argmax(lengths))
            if lengths[k] > self.longest:
                self.longest, self.longest_start = int(lengths[k]), offset + int(firsts[done][k])
            self.stuck += int(lengths[lengths >= STUCK_RUN].sum())
        if open_end:
            self.value, self.length, self.start = float(y[-1]), int(lasts[-1] - firsts[-1]) + 2, offset + int(firsts[-1])
        else:
            self.value, self.length, self.start = float(y[-1]), 1, offset + n - 1

    def report(self) -> dict:
        """Close the last run; the report's fields."""
        self._end()
        self.length = 0
        return dict(stuck_samples=self.stuck, longest_run=self.longest, longest_run_start=self.longest_start)
