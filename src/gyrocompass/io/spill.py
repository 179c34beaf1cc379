"""A record made of pieces that each cost a decode (Parquet row groups, a session's segments),
decoded once.

The Allan deviations read a long record several times over: the pass itself and, for the
longest taus, readers ``m``, ``2m`` and ``3m`` samples behind it
(:mod:`gyrocompass.core.allan.deviations`).  From a ``.npy`` every such read is a copy out of
the page cache; from Parquet each one decompresses its row group again (5.5 times over at 1e8
samples in row groups of 2**20), unless the pieces between the readers stay in memory (hundreds
of MB).

:class:`SpilledSource` decodes each piece once, in order, as the pass reaches it, and
writes its float64 samples to an unlinked temporary file (``tempfile.TemporaryFile``: in
``TMPDIR``, gone when the process ends, however it ends; 8 bytes a sample of disk).  Every later
read comes back from that file as a ``.npy``'s does.  A read far ahead of the pieces written
(a sample of the record taken before the pass) is decoded where it lies and does not
write the pieces before it, but is written to its own place in the file, so that the pass
reads it back there instead of decoding it again (the screening's noise estimate reads 16 blocks
spread over the record before the pass: 16 of 95 row groups at 1e8 samples, decoded
twice before, 0.4 s); the file starts at the piece first read (a window's start).  If the file
cannot be made or written (a full disk), the pieces are decoded again wherever they are read, as
without it: slower, never different.

The decoding stays on the reading thread: in a thread of its own, beside an analysis that holds
the GIL, each of its returns to Python waited for the interpreter's switch interval and the
piece took three times as long.  The writes go to a thread of their own (a few system calls a
piece, which hold no GIL): the kernel's work of taking new pages for the file (0.3 s for 1e8
samples where its memory was recently used, 1.5 s where it was not, on a virtual machine that
hands freed memory back to its host) then runs beside the decoding instead of after it.  The
last two pieces decoded stay in memory until their writes are done, and reads of them are
served from there; a read from the file waits only for the writes of the pieces it reads (the
readers behind the pass read pieces long written: waiting for every write under way made them
wait for the newest piece's: a process analysing 1e8 samples from Parquet took 3.18 s against
2.76 s, medians of six, alternated).
"""

from __future__ import annotations

import os
import tempfile
import threading
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor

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
        self._recent: OrderedDict[int, tuple[np.ndarray, Future | None]] = OrderedDict()  # the last pieces, their writes
        self._ahead: set[int] = set()  # pieces past _done already in the file (written by reads far ahead)
        self._writer: ThreadPoolExecutor | None = None
        self._fh = None
        try:
            self._fh = tempfile.TemporaryFile(prefix="gyrocompass-spill-")
        except OSError:
            pass

    def _decode(self, g: int) -> np.ndarray:
        arr = np.ascontiguousarray(self.pieces.load(g), dtype=np.float64)
        count = int(self._starts[g + 1] - self._starts[g])
        if arr.size != count:
            raise ValueError(f"piece {g} holds {arr.size} samples, not the {count} its metadata gives")
        return arr

    def _put(self, g: int, arr: np.ndarray) -> None:
        """Write piece ``g``'s samples to their place in the file (on any thread)."""
        assert self._fh is not None
        fd = self._fh.fileno()
        view = arr.data.cast("B")
        at, written = int(self._starts[g]) * 8, 0
        while written < view.nbytes:
            written += os.pwrite(fd, view[written:], at + written)

    def _write_ahead(self, g: int) -> None:
        """Decode piece ``g`` (far ahead of the pieces written) and write it to its place now."""
        arr = self._decode(g)
        try:
            self._put(g, arr)
        except OSError:  # a full disk: read on as the pieces give it, decoding again
            self.close()
            return
        self._ahead.add(g)

    def _settle(self, start: int, stop: int) -> None:
        """Wait for the writes of the pieces in memory that hold samples ``start .. stop`` (what is
        read from the file must be in it; the writes of others go on beside the read); a failed
        write lets go of the file."""
        for h, (arr, fut) in list(self._recent.items()):
            if fut is None or not (self._starts[h] < stop and start < self._starts[h + 1]):
                continue
            try:
                fut.result()
            except OSError:  # a full disk: read on as the pieces give it, decoding again
                self.close()
                return
            if self._fh is None:
                return
            self._recent[h] = (arr, None)

    def _advance(self) -> None:
        """Decode the next piece and have it written to the file (or take it as written, if a
        read far ahead wrote it)."""
        g = self._done
        if g in self._ahead:
            self._ahead.discard(g)
        else:
            arr = self._decode(g)
            while len(self._recent) >= 2:  # the oldest leaves memory once it is in the file
                old = next(iter(self._recent))
                self._settle(int(self._starts[old]), int(self._starts[old + 1]))
                if self._fh is None:
                    return
                self._recent.pop(old, None)
            if self._writer is None:
                self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="spill-write")
            self._recent[g] = (arr, self._writer.submit(self._put, g, arr))
        self._done = g + 1
        if self._done == len(self._starts) - 1:
            self.pieces.clear_cache()  # all written: the pieces decoded for reads far ahead are not needed

    def _from_recent(self, start: int, stop: int) -> np.ndarray | None:
        """Samples ``start .. stop`` if the pieces in memory hold them all."""
        parts = []
        at = start
        for h, (arr, _) in self._recent.items():
            lo, hi = int(self._starts[h]), int(self._starts[h + 1])
            if lo <= at < hi:
                parts.append(arr[at - lo : min(stop, hi) - lo])
                at = min(stop, hi)
                if at == stop:
                    return parts[0] if len(parts) == 1 else np.concatenate(parts)
        return None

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
                    # far ahead of the pieces written: decoded where it lies and written to its place
                    g0 = int(np.searchsorted(self._starts, start, side="right") - 1)
                    g1 = int(np.searchsorted(self._starts, stop - 1, side="right") - 1)
                    for g in range(g0, g1 + 1):
                        if self._fh is not None and g not in self._ahead:
                            self._write_ahead(g)
                else:
                    while self._fh is not None and self._starts[self._done] < stop:
                        self._advance()
            if self._fh is not None:
                got = self._from_recent(start, stop)
                if got is not None:
                    return got
                self._settle(start, stop)
            if self._fh is None:
                return self.pieces.read(start, stop)
            buf = getattr(self._local, "buf", None)
            if buf is None or buf.size < stop - start:
                buf = self._local.buf = np.empty(max(stop - start, 1 << 18))
            return self._from_file(start, stop, buf)

    def _from_file(self, start: int, stop: int, buf: np.ndarray) -> np.ndarray:
        assert self._fh is not None
        fd = self._fh.fileno()
        out = buf[: stop - start]
        view, at, got = out.data.cast("B"), start * 8, 0
        while got < view.nbytes:
            k = os.preadv(fd, [view[got:]], at + got)
            if k <= 0:
                raise OSError(f"the decoded copy of the record ends early, at byte {at + got}")
            got += k
        return out

    def read_into(self, start: int, stop: int, out: np.ndarray) -> None:
        """Samples ``start`` to ``stop`` into ``out``: straight from the file where they are in it."""
        start, stop = max(0, int(start)), min(int(stop), self.n_samples)
        with self._lock:
            if (self._fh is not None and self._first is not None and self._starts[self._first] <= start
                    and stop <= self._starts[self._done] and out.dtype == np.float64 and out.flags.c_contiguous):
                got = self._from_recent(start, stop)
                if got is not None:
                    out[: stop - start] = got
                    return
                self._settle(start, stop)
                if self._fh is not None:
                    self._from_file(start, stop, out)
                    return
        out[: stop - start] = self.read(start, stop)

    def close(self) -> None:
        """Let go of the file (also when the source is dropped); reads then decode the pieces."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.shutdown(wait=True)  # (a write under way ends before its file does)
        self._recent.clear()
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
