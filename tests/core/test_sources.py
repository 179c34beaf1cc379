"""A record read in pieces (Parquet row groups, session segments) by several readers at once."""

import numpy as np

from gyrocompass.core.records.sources import SegmentedSource


def test_readers_at_several_places_each_keep_their_piece():
    # the Allan deviations' long terms read the record at a few offsets beside the main pass: a
    # piece must be loaded once per reader that passes it, not once per turn of every reader
    data = np.arange(64 * 1000, dtype=np.float64)
    loads = []

    def load(i):
        loads.append(i)
        return data[i * 1000 : (i + 1) * 1000].copy()

    src = SegmentedSource([1000] * 64, load, cache_bytes=8 * 8000)
    offsets = [0, 5000, 20000]
    for start in range(0, 64000, 250):  # the readers take turns, 250 samples each
        for o in offsets:
            if start + o < 64000:
                got = src.read(start + o, start + o + 250)
                assert np.array_equal(got, data[start + o : start + o + 250])
    assert len(loads) <= sum(64 - o // 1000 for o in offsets)  # (fewer where a piece is still held)
    # and within its memory: a cache of 8 pieces never holds more
    assert len(src._cache) <= 8
