import gzip

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from gyrocompass.core.errors import InputError
from gyrocompass.io.recordings import open_recording


def _write_csv(path, header, rows, sep=","):
    with open(path, "w") as fh:
        fh.write(sep.join(header) + "\n")
        for r in rows:
            fh.write(sep.join(str(v) for v in r) + "\n")


@pytest.fixture
def samples():
    rng = np.random.default_rng(0)
    t = np.arange(500) / 50.0
    y = rng.normal(size=500)
    return t, y


def test_csv_with_time_column_and_unit_suffix(tmp_path, samples):
    t, y = samples
    p = tmp_path / "a.csv"
    _write_csv(p, ["time_s", "gyro_rad_s"], zip(t, y))
    rec = open_recording(p)
    assert rec.units == "rad/s" and rec.column == "gyro_rad_s"
    assert rec.rate_hz == pytest.approx(50.0)
    assert rec.time.uniform
    np.testing.assert_allclose(rec.source.read(0, 500), y)


def test_tsv_gzip_and_column_by_index(tmp_path, samples):
    t, y = samples
    p = tmp_path / "a.tsv.gz"
    with gzip.open(p, "wt") as fh:
        fh.write("time_s\tx\ty\n")
        for a, b in zip(t, y):
            fh.write(f"{a}\t{b}\t{2 * b}\n")
    rec = open_recording(p, column=2, units="deg/h")
    assert rec.column == "y" and rec.units == "deg/h" and rec.to_deg_s == pytest.approx(1 / 3600)
    np.testing.assert_allclose(rec.source.read(0, 3), 2 * y[:3])


def test_npy_npz_parquet(tmp_path, samples):
    t, y = samples
    np.save(tmp_path / "a.npy", np.column_stack([y, 2 * y]))
    rec = open_recording(tmp_path / "a.npy", column=1, units="deg/s", rate_hz=50.0)
    np.testing.assert_allclose(rec.source.read(10, 20), 2 * y[10:20])
    np.savez(tmp_path / "a.npz", time_s=t, rate_deg_s=y)
    rec = open_recording(tmp_path / "a.npz")
    assert rec.rate_hz == pytest.approx(50.0) and rec.units == "deg/s"
    table = pa.table({"time_s": t, "rate_deg_s": y})
    pq.write_table(table, tmp_path / "a.parquet", row_group_size=64)
    rec = open_recording(tmp_path / "a.parquet")
    np.testing.assert_allclose(rec.source.read(60, 200), y[60:200])  # across row groups
    assert rec.n_samples == 500


@pytest.mark.parametrize(
    "content,match",
    [
        (b"", "is empty"),
        (b"\x00\x01\x02binary", "binary"),
        (b"time_s,rate_deg_s\n", "no data rows"),
        (b"time_s,rate_deg_s\n0,1\n0.1,abc\n0.2,3\n", "non-numeric cell at data row 2"),
        (b"time_s,rate_deg_s\n0,1\n0.1,2\n0.1,3\n", "duplicated time stamp"),
        (b"time_s,rate_deg_s\n0,1\n0.2,2\n0.1,3\n", "backward time stamp"),
        (b"time_s,rate\n0,1\n0.1,2\n0.2,3\n", "unit of column 'rate' is unknown"),
        (b"a,b\n0,1\n1,2\n", "cannot tell which column"),
    ],
)
def test_bad_files_are_named_in_one_line(tmp_path, content, match):
    p = tmp_path / "bad.csv"
    p.write_bytes(content)
    with pytest.raises(InputError, match=match) as info:
        open_recording(p)
    assert "\n" not in str(info.value) and str(p) in str(info.value)


def test_missing_unknown_column_and_bad_rate(tmp_path, samples):
    with pytest.raises(InputError, match="no such file"):
        open_recording(tmp_path / "nope.csv")
    t, y = samples
    p = tmp_path / "a.csv"
    _write_csv(p, ["time_s", "gyro_deg_s"], zip(t, y))
    with pytest.raises(InputError, match="no column named 'zz'"):
        open_recording(p, column="zz")
    with pytest.raises(InputError, match="sampling rate -1"):
        open_recording(p, rate_hz=-1)
    with pytest.raises(InputError, match="unit 'furlong'"):
        open_recording(p, units="furlong")
    np.save(tmp_path / "b.npy", y)
    with pytest.raises(InputError, match="--rate"):
        open_recording(tmp_path / "b.npy", units="deg/s")


def test_gaps_and_jitter_are_named_not_resampled(tmp_path):
    t = np.arange(1000) / 100.0
    t[600:] += 2.5  # a 2.5 s gap
    p = tmp_path / "gap.csv"
    _write_csv(p, ["time_s", "rate_deg_s"], zip(t, np.zeros(1000)))
    rec = open_recording(p)
    assert rec.n_samples == 1000
    assert rec.time.n_gaps == 1 and rec.time.largest_gap_s == pytest.approx(2.51)
    assert rec.time.first_gap_at_s == pytest.approx(5.99)
    assert any("gap" in w for w in rec.time.warnings())


@pytest.mark.parametrize("header,stamp", [
    ("time_ms,rate_deg_s", lambda i: f"{10 * i}"),                      # milliseconds
    ("timestamp,rate_deg_s", lambda i: f"{1765000000 + i / 100:.2f}"),   # epoch seconds
    ("timestamp,rate_deg_s", lambda i: f"{1765000000000000000 + 10_000_000 * i}"),  # epoch ns
    ("%time,field.angular_velocity.x", lambda i: f"{1765000000000000000 + 10_000_000 * i}"),  # rostopic echo -p
])
def test_time_columns_in_other_units_give_the_rate(tmp_path, header, stamp):
    p = tmp_path / "t.csv"
    p.write_text(header + "\n" + "".join(f"{stamp(i)},{0.01 * (i % 7)}\n" for i in range(500)))
    rec = open_recording(p)
    assert rec.rate_hz == pytest.approx(100.0, rel=1e-6) and rec.time.uniform
    assert rec.units == ("rad/s" if "angular_velocity" in header else "deg/s")


def test_an_excel_export_with_semicolons_decimal_commas_and_comment_lines(tmp_path):
    p = tmp_path / "eu.csv"
    rows = "".join(f"{i / 100:.2f};{0.25 + 0.01 * (i % 5):.3f}\n".replace(".", ",") for i in range(200))
    p.write_text("# logger export\n# sensor: lab gyro\ntime_s;rate_deg_s\n" + rows)
    rec = open_recording(p)
    assert rec.rate_hz == pytest.approx(100.0) and rec.n_samples == 200
    y = rec.source.read(0, 5)
    np.testing.assert_allclose(y, [0.25, 0.26, 0.27, 0.28, 0.29])


def test_a_headerless_csv_keeps_its_first_sample(tmp_path):
    p = tmp_path / "raw.csv"
    p.write_text("".join(f"{0.1 * i:.1f},{i}\n" for i in range(50)))
    rec = open_recording(p, column=0, units="deg/s", rate_hz=10.0)
    assert rec.n_samples == 50 and rec.source.read(0, 2).tolist() == [0.0, 0.1]
    with pytest.raises(InputError, match="cannot tell which column"):
        open_recording(p, units="deg/s", rate_hz=10.0)


def test_a_two_column_npy_needs_a_column(tmp_path):
    p = tmp_path / "two.npy"
    np.save(p, np.arange(30.0).reshape(10, 3))
    with pytest.raises(InputError, match="holds 3 columns and names none"):
        open_recording(p, units="deg/s", rate_hz=1.0)
    assert open_recording(p, column=2, units="deg/s", rate_hz=1.0).source.read(0, 2).tolist() == [2.0, 5.0]
