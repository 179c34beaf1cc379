"""A long Parquet record is decoded once for the Allan analysis' several readers, and gives the
very figures a .npy of the same samples gives, also when no temporary file can be written."""

import errno
import json
import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from gyrocompass.analysis.allan_analysis import characterize_recording
from gyrocompass.core.allan import analyse_source
from gyrocompass.core.records.sources import ArraySource, SegmentedSource, SliceSource
from gyrocompass.io import spill
from gyrocompass.io.recordings import ParquetSource, open_recording

ROWS = 1 << 14  # samples a row group
GROUPS = 160  # 2.6 M samples: 21 MB of float64, made to spill below (a real one spills above 64 MB)


@pytest.fixture(autouse=True)
def spill_above_one_megabyte(monkeypatch):
    monkeypatch.setattr(spill, "SPILL_ABOVE_BYTES", 1 << 20)


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    d = tmp_path_factory.mktemp("spill")
    rng = np.random.default_rng(7)
    # white noise and a random walk: the long taus, which the readers ahead serve, carry signal
    y = 0.01 * rng.standard_normal(ROWS * GROUPS) + np.cumsum(1e-5 * rng.standard_normal(ROWS * GROUPS))
    path = d / "rec.parquet"
    with pq.ParquetWriter(path, pa.schema([("rate_deg_s", pa.float64())])) as w:
        for g in range(GROUPS):
            w.write_table(pa.table({"rate_deg_s": y[g * ROWS : (g + 1) * ROWS]}))
    return path, y


def counted(path):
    src = ParquetSource(str(path), "rate_deg_s")
    loads = []
    load = src.load

    def counting(g):
        loads.append(g)
        return load(g)

    src.load = counting
    return src, loads


def deviations(source, n):
    # a window span short enough that the taus from 2**15 samples on are served by readers ahead
    res = analyse_source(source, fs_hz=100.0, kinds=("oadev", "mdev", "ohdev"), window_span=1 << 16, chunk=1 << 13)
    return {k: res[k].value for k in ("oadev", "mdev", "ohdev")}


def test_each_row_group_is_decoded_once_and_the_figures_are_the_arrays(record):
    path, y = record
    want = deviations(ArraySource(y), y.size)

    plain, plain_loads = counted(path)
    plain._cache_bytes = 8 * ROWS * 8  # (eight pieces held, as 64 MB holds eight row groups of 2**20)
    got_plain = deviations(plain, y.size)
    once, once_loads = counted(path)
    src = spill.decoded_once(once)
    assert isinstance(src, spill.SpilledSource)
    got_once = deviations(src, y.size)

    for k in want:  # the same sums in the same order: equal to the last bit
        assert np.array_equal(got_once[k], want[k], equal_nan=True), k
        assert np.array_equal(got_plain[k], want[k], equal_nan=True), k
    assert sorted(once_loads) == list(range(GROUPS))  # each piece once
    assert len(plain_loads) > 1.5 * GROUPS  # where the readers ahead decode pieces again


def test_a_sample_taken_far_ahead_does_not_decode_the_record_before_it(record):
    path, y = record
    pieces, loads = counted(path)
    src = spill.SpilledSource(pieces)
    got = src.read(ROWS * 150 + 5, ROWS * 150 + 105)  # (the screening's noise estimate, up front)
    assert np.array_equal(got, y[ROWS * 150 + 5 : ROWS * 150 + 105])
    assert loads == [150]
    assert np.array_equal(src.read(0, 1000), y[:1000])
    assert loads == [150, 0]


def test_the_screenings_blocks_read_up_front_are_not_decoded_again(record):
    # the whole characterisation: the screening's noise estimate reads blocks spread over the
    # record before the first pass, which then reads the record from its start
    path, y = record
    pieces, loads = counted(path)
    rec = open_recording(str(path), column=None, units="deg/s", rate_hz=100.0)
    rec.source = spill.SpilledSource(pieces)
    got = characterize_recording(rec).as_dict()
    want = characterize_recording(open_recording(str(path), column=None, units="deg/s", rate_hz=100.0)).as_dict()
    assert loads != sorted(loads)  # blocks far ahead were read first
    assert sorted(loads) == list(range(GROUPS))  # and yet each piece was decoded once
    for key in ("oadev", "noise", "outliers", "n_samples"):
        assert json.dumps(got[key], sort_keys=True) == json.dumps(want[key], sort_keys=True), key


def test_a_window_is_decoded_once_from_its_start(record):
    # (allan --window): the file starts at the window's first piece, nothing before it is decoded
    path, y = record
    pieces, loads = counted(path)
    pieces._cache_bytes = 8 * ROWS * 8  # (as in the first test)
    src = spill.decoded_once(pieces)
    a, b = ROWS * 40 + 123, ROWS * 150
    got = deviations(SliceSource(src, a, b), b - a)
    want = deviations(ArraySource(y[a:b]), b - a)
    for k in want:
        assert np.array_equal(got[k], want[k], equal_nan=True), k
    assert sorted(loads) == list(range(40, 150))


def test_a_full_disk_falls_back_to_decoding_again(record, monkeypatch):
    path, y = record
    real = os.pwrite
    calls = []

    def pwrite(fd, data, offset):
        calls.append(offset)
        if len(calls) > 20:  # the disk fills after 20 pieces
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, data, offset)

    monkeypatch.setattr(spill.os, "pwrite", pwrite)
    src = spill.decoded_once(ParquetSource(str(path), "rate_deg_s"))
    got = deviations(src, y.size)
    want = deviations(ArraySource(y), y.size)
    for k in want:
        assert np.array_equal(got[k], want[k], equal_nan=True), k
    assert src._fh is None


def test_no_temporary_directory_falls_back_to_decoding_again(record, monkeypatch, tmp_path):
    path, y = record
    monkeypatch.setattr(spill.tempfile, "tempdir", str(tmp_path / "not-there"))
    src = spill.decoded_once(ParquetSource(str(path), "rate_deg_s"))
    assert src._fh is None
    got = deviations(src, y.size)
    want = deviations(ArraySource(y), y.size)
    for k in want:
        assert np.array_equal(got[k], want[k], equal_nan=True), k


def test_a_short_record_and_other_sources_are_left_as_they_are(tmp_path):
    src = SegmentedSource([1000] * 4, lambda i: np.zeros(1000))
    assert spill.decoded_once(src) is src
    arr = ArraySource(np.zeros(10))
    assert spill.decoded_once(arr) is arr


def test_the_allan_command_on_parquet_and_npy_agrees(record, tmp_path):
    # the whole characterisation (deviations, screening, noise terms) of the two files of the same samples
    path, y = record
    npy = tmp_path / "rec.npy"
    np.save(npy, y)
    a = characterize_recording(open_recording(str(npy), column=None, units="deg/s", rate_hz=100.0)).as_dict()
    rec = open_recording(str(path), column=None, units="deg/s", rate_hz=100.0)
    rec.source = spill.decoded_once(rec.source)
    b = characterize_recording(rec).as_dict()
    for key in ("oadev", "noise", "outliers", "n_samples"):
        assert json.dumps(a[key], sort_keys=True) == json.dumps(b[key], sort_keys=True), key


def test_reads_into_a_callers_buffer_are_the_samples(record, tmp_path):
    # the Allan passes read into buffers of their own (read_into): the same samples as read(),
    # from a .npy of one float64 column (straight from the file), of another type or of two
    # columns (through read), from the decoded copy, and from a time window of either
    from gyrocompass.core.records.sources import read_into
    from gyrocompass.io.recordings import NpySource

    path, y = record
    np.save(tmp_path / "one.npy", y)
    np.save(tmp_path / "f32.npy", y.astype(np.float32))
    np.save(tmp_path / "two.npy", np.column_stack([y, -y]))
    spilled = spill.SpilledSource(ParquetSource(str(path), "rate_deg_s"))
    spilled.read(0, y.size)  # all of it decoded and written
    sources = {"npy": (NpySource(str(tmp_path / "one.npy")), y),
               "float32": (NpySource(str(tmp_path / "f32.npy")), y.astype(np.float32).astype(float)),
               "second column": (NpySource(str(tmp_path / "two.npy"), 1), -y),
               "spilled": (spilled, y),
               "window of the spilled": (SliceSource(spilled, 1000, y.size - 5), y[1000 : y.size - 5]),
               "array": (ArraySource(y), y)}
    out = np.full(70_000, np.nan)
    for name, (src, want) in sources.items():
        for a, b in ((0, 10), (ROWS - 3, ROWS + 60_000), (want.size - 7, want.size)):
            got = read_into(src, a, b, out)
            assert got.base is out or got is out, name
            assert np.array_equal(got, want[a:b]), (name, a, b)
            assert np.array_equal(got, src.read(a, b)), (name, a, b)
