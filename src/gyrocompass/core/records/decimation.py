"""Fixed-size buffers that decimate as a run grows: the view's memory does not grow with its length.

:class:`MinMaxSeries` keeps, per time bucket, the least and the largest value and their mean
(a spike stays visible however far the trace is squeezed); when it holds ``capacity`` buckets
it merges neighbours in pairs and doubles the bucket width.  :class:`PointSeries` keeps points
(an estimate per pair, a move) and, when full, every other one (the last always kept).
"""

from __future__ import annotations

import math

import numpy as np


class MinMaxSeries:
    """Min, max and mean of a sampled value per time bucket, at most ``capacity`` buckets.

    Parameters
    ----------
    capacity : int
        The most buckets held (about the pixel columns of a plot).
    first_width_s : float
        The buckets' width until the first merge, s.
    """

    def __init__(self, capacity: int = 1200, first_width_s: float = 1.0) -> None:
        if capacity < 2 or not first_width_s > 0:
            raise ValueError(f"capacity={capacity} must be >= 2 and first_width_s={first_width_s} > 0")
        self.capacity, self.width_s = int(capacity), float(first_width_s)
        self.t0_s: float | None = None
        self._lo = np.full(capacity, np.inf)
        self._hi = np.full(capacity, -np.inf)
        self._sum = np.zeros(capacity)
        self._n = np.zeros(capacity, dtype=np.int64)
        self.used = 0  # buckets from the first to the last that holds a sample

    def add(self, t_s: np.ndarray, values: np.ndarray) -> None:
        """Take samples (times in s, ascending or not); non-finite values are left out."""
        t = np.asarray(t_s, dtype=float)
        v = np.asarray(values, dtype=float)
        keep = np.isfinite(t) & np.isfinite(v)
        t, v = t[keep], v[keep]
        if t.size == 0:
            return
        if self.t0_s is None:
            self.t0_s = float(t.min())
        t = np.maximum(t, self.t0_s)
        while (t.max() - self.t0_s) / self.width_s >= self.capacity:
            self._merge()
        k = ((t - self.t0_s) / self.width_s).astype(np.int64)
        np.minimum.at(self._lo, k, v)
        np.maximum.at(self._hi, k, v)
        np.add.at(self._sum, k, v)
        np.add.at(self._n, k, 1)
        self.used = max(self.used, int(k.max()) + 1)

    def _merge(self) -> None:
        c = self.capacity
        half = (c + 1) // 2
        lo = np.full(c, np.inf)
        hi = np.full(c, -np.inf)
        s = np.zeros(c)
        n = np.zeros(c, dtype=np.int64)
        pad = 2 * half - c
        for src, dst, fill, op in ((self._lo, lo, np.inf, np.minimum), (self._hi, hi, -np.inf, np.maximum)):
            a = np.concatenate([src, np.full(pad, fill)]).reshape(half, 2)
            dst[:half] = op(a[:, 0], a[:, 1])
        s[:half] = np.concatenate([self._sum, np.zeros(pad)]).reshape(half, 2).sum(axis=1)
        n[:half] = np.concatenate([self._n, np.zeros(pad, dtype=np.int64)]).reshape(half, 2).sum(axis=1)
        self._lo, self._hi, self._sum, self._n = lo, hi, s, n
        self.width_s *= 2.0
        self.used = math.ceil(self.used / 2)

    def columns(self) -> dict[str, list[float | None]]:
        """``t_s`` (bucket centres), ``min``, ``max`` and ``mean`` of the buckets that hold samples."""
        if self.t0_s is None:
            return {"t_s": [], "min": [], "max": [], "mean": []}
        k = np.flatnonzero(self._n[: self.used] > 0)
        t = self.t0_s + (k + 0.5) * self.width_s
        mean = self._sum[k] / self._n[k]
        return {"t_s": t.tolist(), "min": self._lo[k].tolist(), "max": self._hi[k].tolist(), "mean": mean.tolist()}


class PointSeries:
    """Points of a few named values, at most ``capacity`` (plus the latest): every ``stride``-th
    point is kept, and when they fill the buffer every other one goes and the stride doubles, so
    the points stay evenly spread over the whole run."""

    def __init__(self, names: tuple[str, ...], capacity: int = 2000) -> None:
        if capacity < 4:
            raise ValueError(f"capacity={capacity} must be >= 4")
        self.names, self.capacity = tuple(names), int(capacity)
        self.rows: list[tuple[float, ...]] = []
        self.latest: tuple[float, ...] | None = None
        self.stride = 1
        self.total = 0  # points ever added

    def add(self, *values: float) -> None:
        """One point, its values in the order of ``names``."""
        if len(values) != len(self.names):
            raise ValueError(f"{len(values)} values for {len(self.names)} names")
        row = tuple(float(v) for v in values)
        if self.total % self.stride == 0:
            self.rows.append(row)
            if len(self.rows) > self.capacity:
                self.rows = self.rows[::2]
                self.stride *= 2
        self.latest = row
        self.total += 1

    def columns(self) -> dict[str, list[float | None]]:
        """Each name's values (non-finite ones as None, which JSON and the plot take as gaps),
        the latest point last."""
        rows = self.rows + ([self.latest] if self.latest is not None and (not self.rows or self.rows[-1] is not self.latest)
                            else [])
        cols: dict[str, list[float | None]] = {n: [] for n in self.names}
        for row in rows:
            for n, v in zip(self.names, row):
                cols[n].append(v if math.isfinite(v) else None)
        return cols
