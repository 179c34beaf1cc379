"""Sample sources: what the streaming analyses read.

A source gives random access to a long record of one channel without holding it in memory.
Files become sources in :mod:`gyrocompass.io`; in-memory arrays through :class:`ArraySource`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class RateSource(Protocol):
    """Random-access samples of one channel.

    ``read(start, stop)`` returns samples ``start .. stop-1`` as a float64 array, which the
    caller only reads, and only until its next read from the same source (file sources reuse
    one buffer).  A source may also offer ``read_into(start, stop, out)``, which puts the same
    samples into the caller's ``out`` with no copy of its own (:func:`read_into`).
    """

    n_samples: int

    def read(self, start: int, stop: int) -> np.ndarray:
        """Samples ``start`` to ``stop`` (a slice of the whole record), deg/s."""
        ...


def read_into(source, start: int, stop: int, out: np.ndarray) -> np.ndarray:
    """Samples ``start .. stop-1`` of ``source`` (``stop`` within the record) into ``out[:stop - start]``,
    through its ``read_into`` where it has one (a file read straight into ``out``), else copied
    from :meth:`RateSource.read`; returns that part of ``out``."""
    dst = out[: max(0, stop - start)]
    if dst.size:
        into = getattr(source, "read_into", None)
        if into is not None:
            into(start, stop, dst)
        else:
            dst[...] = source.read(start, stop)
    return dst


class ArraySource:
    """A :class:`RateSource` over an in-memory array."""

    def __init__(self, rate) -> None:
        arr = np.asarray(rate, dtype=np.float64)
        if arr.ndim != 1:
            raise ValueError(f"rate must be one-dimensional, got shape {arr.shape}")
        self._rate = arr
        self.n_samples = int(arr.size)

    def read(self, start: int, stop: int) -> np.ndarray:
        """Samples ``start`` to ``stop`` of the array."""
        return self._rate[start:stop]


class SliceSource:
    """Samples ``start`` to ``stop`` of another :class:`RateSource` (a time window, the piece
    between two gaps), read through it."""

    def __init__(self, source, start: int, stop: int) -> None:
        n = int(source.n_samples)
        if not 0 <= start < stop <= n:
            raise ValueError(f"samples {start} to {stop} are not inside the record's {n}")
        self.source, self.start = source, int(start)
        self.n_samples = int(stop - start)

    def read(self, start: int, stop: int) -> np.ndarray:
        """Samples ``start`` to ``stop`` of the slice."""
        stop = min(stop, self.n_samples)
        return self.source.read(self.start + start, self.start + stop)

    def read_into(self, start: int, stop: int, out: np.ndarray) -> None:
        """Samples ``start`` to ``stop`` of the slice into ``out`` (:func:`read_into`)."""
        read_into(self.source, self.start + start, self.start + min(stop, self.n_samples), out)


class SegmentedSource:
    """A :class:`RateSource` over consecutive pieces (row groups, session segments).

    ``sizes[i]`` samples are in piece ``i``, which ``load(i)`` returns as a float64 array.  The
    pieces loaded last are kept (up to ``cache_bytes``, at least two): an analysis reads the record
    with several readers at once (the Allan deviations' long terms read it at a few offsets beside
    the main pass), and each reader's current piece must stay loaded, or every reader's turn
    decodes its piece again.  Reads may come from two threads.

    ``starts`` holds each piece's first sample (and, last, the record's length); ``load(i)``
    decodes piece ``i`` afresh.
    """

    def __init__(self, sizes, load, *, cache_bytes: int = 1 << 26) -> None:
        import threading
        from collections import OrderedDict

        self.starts = np.concatenate(([0], np.cumsum(np.asarray(sizes, dtype=np.int64)))).astype(np.int64)
        self.load = load
        self.n_samples = int(self.starts[-1])
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_bytes = int(cache_bytes)
        self._lock = threading.Lock()

    def _piece(self, i: int) -> np.ndarray:
        with self._lock:
            got = self._cache.get(i)
            if got is not None:
                self._cache.move_to_end(i)
                return got
        got = self.load(i)  # outside the lock: the other thread's reader decodes its own piece meanwhile
        with self._lock:
            self._cache[i] = got
            self._cache.move_to_end(i)
            held = sum(a.nbytes for a in self._cache.values())
            while len(self._cache) > 2 and held > self._cache_bytes:
                held -= self._cache.popitem(last=False)[1].nbytes
            return got

    def clear_cache(self) -> None:
        """Let go of the pieces held."""
        with self._lock:
            self._cache.clear()

    def read(self, start: int, stop: int) -> np.ndarray:
        """Samples ``start`` to ``stop``, gathered across segments."""
        start, stop = max(0, start), min(stop, self.n_samples)
        if stop <= start:
            return np.empty(0)
        g0 = int(np.searchsorted(self.starts, start, side="right") - 1)
        g1 = int(np.searchsorted(self.starts, stop - 1, side="right") - 1)
        parts = []
        for g in range(g0, g1 + 1):
            arr = self._piece(g)
            lo = max(start, self.starts[g]) - self.starts[g]
            hi = min(stop, self.starts[g + 1]) - self.starts[g]
            parts.append(arr[lo:hi])
        return parts[0] if len(parts) == 1 else np.concatenate(parts)


class PhaseToRateSource:
    """Rate from phase (integrated angle) samples: ``(x[k+1] - x[k]) * fs``; one sample fewer."""

    def __init__(self, phase: RateSource, fs_hz: float) -> None:
        self._phase = phase
        self._fs = float(fs_hz)
        self.n_samples = max(0, int(phase.n_samples) - 1)

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rates ``start`` to ``stop``, differenced from the phase samples."""
        start, stop = max(0, start), min(stop, self.n_samples)
        if stop <= start:
            return np.empty(0)
        x = np.asarray(self._phase.read(start, stop + 1), dtype=np.float64)
        return np.diff(x) * self._fs
