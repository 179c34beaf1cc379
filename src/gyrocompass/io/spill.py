"""A record made of pieces that each cost a decode (Parquet row groups, a session's segments),
decoded once.

The Allan deviations read a long record several times over: a first pass, then the main pass
and, for the longest taus, sequential readers that run ``m``, ``2m`` and ``3m`` samples ahead of
it (:mod:`gyrocompass.core.allan.deviations`).  From a ``.npy`` every such read is a copy out of
the page cache; from Parquet each one decompresses its row group again (5.5 times over at 1e8
samples in row groups of 2**20), unless the pieces between the readers stay in memory (hundreds
of MB).

:class:`SpilledSource` decodes each piece once, in order, as the first pass reaches it, and
writes its float64 samples to an unlinked temporary file (``tempfile.TemporaryFile``: in
``TMPDIR``, gone when the process ends, however it ends; 8 bytes a sample of disk).  Every later
read comes back from that file as a ``.npy``'s does.  A read far ahead of the pieces written
(a sample of the record taken before the first pass) is decoded where it lies and does not
write the pieces before it; the file starts at the piece first read (a window's start).  If the
file cannot be made or written (a full disk), the pieces are decoded again wherever they are
read, as without it: slower, never different.

The decoding stays on the reading thread: in a thread of its own, beside an analysis that holds
the GIL, each of its returns to Python waited for the interpreter's switch interval and the
piece took three times as long.
"""

from __future__ import annotations

import os
import tempfile
import threading

import numpy as np

from gyrocompass.core.records.sources import SegmentedSource

#: Records up to this many bytes of float64 stay in the pieces' own cache: no file.
SPILL_ABOVE_BYTES = 1 << 26


def decoded_once(source):
    """A source of pieces (:class:`SegmentedSource`) longer than :data:`SPILL_ABOVE_BYTES` as a
    :class:`SpilledSource`; any other source as it is (a ``.npy``, an array, a short record)."""
    if not isinstance(source, SegmentedSource) or source.n_samples * 8 <= SPILL_ABOVE_BYTES:
        return source
    return SpilledSource(source)


class SpilledSource:
    """A :class:`~gyrocompass.core.records.sources.RateSource` over a :class:`SegmentedSource`
    whose pieces are decoded once each (see the module notes).  Reads may come from two threads."""

    def __init__(self, pieces: SegmentedSource) -> None:
        self.pieces = pieces
        self.n_samples = pieces.n_samples
        self._starts = pieces.starts
        self._lock = threading.Lock()
        self._local = threading.local()  # each thread's read buffer
        self._first: int | None = None  # the piece the file starts at: the first read's (a window's start)
        self._done = 0  # the file holds pieces _first .. _done - 1
        self._current: tuple[int, np.ndarray] | None = None  # the piece written last
        self._fh = None
        try:
            self._fh = tempfile.TemporaryFile(prefix="gyrocompass-spill-")
        except OSError:
            pass

    def _advance(self) -> None:
        """Decode the next piece and write it to the file."""
        g = self._done
        arr = np.ascontiguousarray(self.pieces.load(g), dtype=np.float64)
        count = int(self._starts[g + 1] - self._starts[g])
        if arr.size != count:
            raise ValueError(f"piece {g} holds {arr.size} samples, not the {count} its metadata gives")
        assert self._fh is not None
        try:
            view = arr.data.cast("B")
            at, written = int(self._starts[g]) * 8, 0
            while written < view.nbytes:
                written += os.pwrite(self._fh.fileno(), view[written:], at + written)
        except OSError:  # a full disk: read on as the pieces give it, decoding again
            self.close()
            return
        self._current = (g, arr)
        self._done = g + 1
        if self._done == len(self._starts) - 1:
            self.pieces.clear_cache()  # all written: the pieces decoded for reads far ahead are not needed

    def read(self, start: int, stop: int) -> np.ndarray:
        """Samples ``start`` to ``stop``; valid until this thread's next read from this source."""
        start, stop = max(0, int(start)), min(int(stop), self.n_samples)
        if stop <= start:
            return np.empty(0)
        with self._lock:
            if self._first is None:  # the file starts where the record is first read
                self._first = self._done = int(np.searchsorted(self._starts, start, side="right") - 1)
            if start < self._starts[self._first]:  # before it (a window's analysis never reads there)
                return self.pieces.read(start, stop)
            if self._fh is not None and self._starts[self._done] < stop:
                if start >= self._starts[self._done + 1]:
                    # far ahead of the pieces written: decoded where it lies, written in its turn
                    return self.pieces.read(start, stop)
                while self._fh is not None and self._starts[self._done] < stop:
                    self._advance()
            if self._fh is None:
                return self.pieces.read(start, stop)
            cur = self._current
            if cur is not None and self._starts[cur[0]] <= start and stop <= self._starts[cur[0] + 1]:
                lo = start - int(self._starts[cur[0]])
                return cur[1][lo : lo + stop - start]
            fd = self._fh.fileno()
            buf = getattr(self._local, "buf", None)
            if buf is None or buf.size < stop - start:
                buf = self._local.buf = np.empty(max(stop - start, 1 << 18))
            out = buf[: stop - start]
            view, at, got = out.data.cast("B"), start * 8, 0
            while got < view.nbytes:
                k = os.preadv(fd, [view[got:]], at + got)
                if k <= 0:
                    raise OSError(f"the decoded copy of the record ends early, at byte {at + got}")
                got += k
            return out

    def close(self) -> None:
        """Let go of the file (also when the source is dropped); reads then decode the pieces."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
