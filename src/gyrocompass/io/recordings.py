"""Reading rate recordings: CSV/TSV (optionally gzip), NumPy .npy/.npz and Parquet.

Whatever the format, a recording opens as a :class:`Recording`: one rate channel as a
random-access :class:`~gyrocompass.core.records.sources.RateSource` (Parquet and .npy are read piecewise,
so a record far larger than memory is fine), its sampling rate, its declared unit and a report of
its time stamps.  Units come from ``units=`` or from the column name's suffix (``_deg_s``,
``_rad_s``, ``_deg_h``, ``_mdeg_s``).  Time stamps, where there is a time column, are checked:
a duplicated or backward stamp is an error; jitter and gaps are named in the report, and nothing
is resampled.

The project's own recording format is Parquet with columns ``time_s``, ``rate_deg_s``,
``temperature_c``, ``stage_angle_deg`` and the metadata under the key ``gyrocompass`` (JSON).
"""

from __future__ import annotations

import gzip
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gyrocompass.core.conventions import (ACCEL_UNIT_SUFFIXES, ACCEL_UNITS_TO_M_S2, RATE_UNIT_SUFFIXES,
                                          RATE_UNITS_TO_DEG_S)
from gyrocompass.core.records.samples import RECORDING_COLUMNS
from gyrocompass.core.records.sources import ArraySource, RateSource, SegmentedSource
from gyrocompass.core.errors import InputError
from gyrocompass.io.input_files import check_regular_file

#: Time columns by name, with the factor to seconds; None: seconds, unless the stamps' size says
#: epoch milli-, micro- or nanoseconds (:func:`_unitless_time_scale`).  ``%time`` and
#: ``field.header.stamp`` are the columns of ROS's ``rostopic echo -p`` CSV (nanoseconds).
TIME_COLUMN_SCALES: dict[str, float | None] = {
    "time_s": 1.0, "timestamp_s": 1.0, "t_s": 1.0,
    "time_ms": 1e-3, "timestamp_ms": 1e-3, "t_ms": 1e-3,
    "time_us": 1e-6, "timestamp_us": 1e-6,
    "time_ns": 1e-9, "timestamp_ns": 1e-9, "%time": 1e-9, "field.header.stamp": 1e-9,
    "time": None, "t": None, "timestamp": None,
}
TIME_COLUMNS = tuple(TIME_COLUMN_SCALES)
#: A --rate that differs from a time column's rate by more than this fraction is refused.
RATE_MISMATCH = 0.01
METADATA_KEY = b"gyrocompass"
#: A sampling interval deviating from the median by more than this fraction is jitter.
JITTER_TOLERANCE = 0.01
#: An interval longer than this many median intervals is a gap.
GAP_FACTOR = 1.5


@dataclass(frozen=True)
class TimeReport:
    """What the time stamps say about the sampling."""

    source: str  # "time column NAME" or "declared rate"
    rate_hz: float
    uniform: bool
    n_gaps: int = 0
    largest_gap_s: float = 0.0
    first_gap_at_s: float | None = None
    max_jitter_fraction: float = 0.0
    declared_rate_hz: float | None = None
    #: sample indices after which a gap comes (the first 10,000)
    gap_after: tuple[int, ...] = ()

    def as_dict(self) -> dict:
        """The report as plain JSON values."""
        return {
            "source": self.source,
            "rate_hz": self.rate_hz,
            "uniform": self.uniform,
            "n_gaps": self.n_gaps,
            "largest_gap_s": self.largest_gap_s,
            "first_gap_at_s": self.first_gap_at_s,
            "max_jitter_fraction": self.max_jitter_fraction,
        }

    def warnings(self) -> list[str]:
        """One line for every irregularity of the time column (gaps, jitter)."""
        out = []
        if self.n_gaps:
            out.append(
                f"{self.n_gaps} gap(s) in the time stamps, the largest {self.largest_gap_s:g} s, the first at "
                f"t = {self.first_gap_at_s:g} s; samples are analysed as if uniform (--split-gaps analyses the "
                "pieces between them one by one)"
            )
        elif not self.uniform:
            out.append(
                f"sampling intervals vary by up to {100 * self.max_jitter_fraction:.1f} % of the median; "
                "samples are analysed as if uniform"
            )
        if self.declared_rate_hz is not None and abs(self.declared_rate_hz - self.rate_hz) > JITTER_TOLERANCE * self.rate_hz:
            out.append(
                f"declared rate {self.declared_rate_hz:g} Hz differs from the time stamps' {self.rate_hz:g} Hz; "
                "using the declared rate"
            )
        return out


@dataclass
class Recording:
    """One rate channel of a recording file, ready for analysis."""

    path: str
    column: str
    units: str
    source: RateSource
    rate_hz: float
    time: TimeReport
    metadata: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.source.n_samples)

    @property
    def quantity(self) -> str:
        """``"rate"`` (a gyro channel) or ``"acceleration"`` (an accelerometer channel)."""
        return "acceleration" if self.units in ACCEL_UNITS_TO_M_S2 else "rate"

    @property
    def to_deg_s(self) -> float:
        """Factor from the recording's unit to deg/s (a rate channel), or to m/s^2 (an
        accelerometer channel: the analyses are the same, only the names of the terms differ)."""
        if self.units in ACCEL_UNITS_TO_M_S2:
            return ACCEL_UNITS_TO_M_S2[self.units]
        return RATE_UNITS_TO_DEG_S[self.units]


# --------------------------------------------------------------------------------------------
# Helpers


def _fail(path: str, message: str) -> InputError:
    return InputError(f"{path}: {message}")


def _unit_by_suffix(name: str, suffixes: dict[str, str]) -> str | None:
    low = name.lower()
    for suffix, unit in sorted(suffixes.items(), key=lambda kv: -len(kv[0])):
        if low.endswith(suffix):
            return unit
    return None


def units_from_name(name: str) -> str | None:
    """The rate unit a column name declares by its suffix, or None."""
    return _unit_by_suffix(name, RATE_UNIT_SUFFIXES)


def accel_units_from_name(name: str) -> str | None:
    """The acceleration unit a column name declares by its suffix, or None."""
    return _unit_by_suffix(name, ACCEL_UNIT_SUFFIXES)


def _choose_column(path: str, names: list[str], column: str | int | None) -> str:
    if column is not None:
        if isinstance(column, int) or (isinstance(column, str) and column.strip().lstrip("-").isdigit()):
            idx = int(column)
            if not 0 <= idx < len(names):
                raise _fail(path, f"column index {idx} is out of range; the file has {len(names)} columns: {', '.join(names)}")
            return names[idx]
        if column not in names:
            raise _fail(path, f"no column named {column!r}; columns: {', '.join(names)}")
        return column
    data_names = [c for c in names if c.lower() not in TIME_COLUMNS]
    rate_like = [c for c in data_names if units_from_name(c) is not None]
    if len(rate_like) == 1:
        return rate_like[0]
    if len(rate_like) > 1:
        raise _fail(path, f"several rate columns ({', '.join(rate_like)}): choose one with --column")
    if len(data_names) == 1:
        return data_names[0]
    raise _fail(path, f"cannot tell which column is the rate ({', '.join(names)}): choose one with --column")


def _resolve_units(path: str, column: str, units: str | None) -> str:
    found = units_from_name(column) or accel_units_from_name(column)
    if units is not None:
        if units not in RATE_UNITS_TO_DEG_S and units not in ACCEL_UNITS_TO_M_S2:
            raise _fail(path, f"unit {units!r} is not a rate unit; allowed: {', '.join(RATE_UNITS_TO_DEG_S)} "
                              f"(or, for an accelerometer, {', '.join(ACCEL_UNITS_TO_M_S2)})")
        if found is not None and found != units:
            raise InputError(f"--units {units} contradicts column {column!r} of {path}, whose name says {found}: "
                             "leave --units out (or rename the column)")
        return units
    if found is None:
        raise _fail(
            path,
            f"the unit of column {column!r} is unknown: declare it with --units "
            f"({'|'.join(RATE_UNITS_TO_DEG_S)}) or name the column with a suffix such as _deg_s",
        )
    return found


def _check_rate(rate_hz) -> float | None:
    if rate_hz is None:
        return None
    try:
        r = float(rate_hz)
    except (TypeError, ValueError):
        raise InputError(f"the sampling rate {rate_hz!r} is not a number (Hz)") from None
    if not (math.isfinite(r) and r > 0):
        raise InputError(f"the sampling rate {rate_hz} Hz must be finite and > 0")
    return r


def _time_column(names: list[str], rate_column: str) -> str | None:
    return next((c for c in names if c.lower() in TIME_COLUMN_SCALES and c != rate_column), None)


def _unitless_time_scale(first_stamp: float) -> float:
    """Seconds, or epoch ms, us or ns by the size of the first stamp (2001 onwards)."""
    size = abs(first_stamp)
    if size >= 1e17:
        return 1e-9
    if size >= 1e14:
        return 1e-6
    if size >= 1e11:
        return 1e-3
    return 1.0


class _TimeChecker:
    """Streaming check of a time column: monotonic, uniform, gaps (stamps in seconds)."""

    def __init__(self, path: str, name: str) -> None:
        self.path = path
        self.name = name
        self.scale = TIME_COLUMN_SCALES.get(name.lower())
        self.origin: int | None = None
        self.last: float | None = None
        self.index = 0
        self.dts: list[np.ndarray] = []
        self.first_t: float | None = None
        self.n = 0

    def feed(self, t: np.ndarray) -> None:
        t = np.asarray(t)
        if t.size == 0:
            return
        if self.scale is None:
            self.scale = _unitless_time_scale(float(t[0])) if np.isfinite(float(t[0])) else 1.0
        if t.dtype.kind in "iu":
            # integer stamps (epoch ns): subtract the first in integers, then scale, so that
            # float64 keeps the sub-microsecond steps (1.7e18 ns holds 256 ns as a float)
            if self.origin is None:
                self.origin = int(t[0])
            t = (t.astype(np.int64) - self.origin).astype(float) * self.scale
            offset = self.origin * self.scale
        else:
            offset = 0.0
            t = t.astype(float) * self.scale
        if not np.all(np.isfinite(t)):
            bad = int(np.flatnonzero(~np.isfinite(t))[0])
            raise _fail(self.path, f"time stamp at row {self.index + bad} is {t[bad]!r}")
        if self.first_t is None:
            self.first_t = float(t[0]) + offset
        full = t if self.last is None else np.concatenate(([self.last], t))
        dt = np.diff(full)
        back = np.flatnonzero(dt <= 0)
        if back.size:
            i = int(back[0]) + (self.index - (0 if self.last is None else 1))
            kind = "duplicated" if dt[back[0]] == 0 else "backward"
            raise _fail(
                self.path,
                f"{kind} time stamp in column {self.name!r} at row {i + 1} "
                f"({full[back[0]]:g} s then {full[back[0] + 1]:g} s)",
            )
        self.dts.append(dt)
        self.last = float(t[-1])
        self.index += t.size
        self.n += t.size

    def report(self, declared_rate_hz: float | None) -> TimeReport:
        if self.n < 2:
            raise _fail(self.path, "needs at least two time stamps")
        dt = np.concatenate(self.dts)
        med = float(np.median(dt))
        # 12 significant digits: time stamps printed in decimal make 1/dt a hair off (100.00000000002)
        rate = float(f"{1.0 / med:.12g}")
        dev = np.abs(dt / med - 1.0)
        gaps = np.flatnonzero(dt > GAP_FACTOR * med)
        jitter = float(dev[dt <= GAP_FACTOR * med].max()) if dev.size else 0.0
        first_gap = None
        if gaps.size:
            first_gap = float(self.first_t + np.sum(dt[: gaps[0]]))
        if declared_rate_hz is not None and abs(declared_rate_hz / rate - 1.0) > RATE_MISMATCH:
            raise InputError(f"--rate {declared_rate_hz:g} Hz contradicts the time column {self.name!r} of {self.path} "
                             f"({rate:.6g} Hz): leave --rate out, the time stamps give the rate")
        return TimeReport(
            source=f"time column {self.name}",
            rate_hz=declared_rate_hz if declared_rate_hz is not None else rate,
            uniform=gaps.size == 0 and jitter <= JITTER_TOLERANCE,
            n_gaps=int(gaps.size),
            largest_gap_s=float(dt[gaps].max()) if gaps.size else 0.0,
            first_gap_at_s=first_gap,
            max_jitter_fraction=jitter,
            declared_rate_hz=declared_rate_hz,
            gap_after=tuple(int(i) for i in gaps[:10_000]),
        )


def _declared_time(rate_hz: float | None, path: str) -> TimeReport:
    if rate_hz is None:
        raise _fail(path, "has no time column: give the sampling rate with --rate HZ")
    return TimeReport(source="declared rate", rate_hz=rate_hz, uniform=True)


# --------------------------------------------------------------------------------------------
# Sources over files


class NpySource:
    """Piecewise reads of a one- or two-dimensional .npy array (no memory map, bounded RSS)."""

    def __init__(self, path: str, column: int = 0) -> None:
        self.path = path
        with open(path, "rb") as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
            else:
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
            self.offset = fh.tell()
        if dtype.hasobject or dtype.kind not in "fiu":
            raise _fail(path, f"holds {dtype} data, not numbers")
        if len(shape) not in (1, 2) or (len(shape) == 2 and fortran):
            raise _fail(path, f"array of shape {shape} (C order, 1-D or 2-D) expected")
        self.dtype = dtype
        self.n_samples = int(shape[0])
        self.width = 1 if len(shape) == 1 else int(shape[1])
        if not 0 <= column < self.width:
            raise _fail(path, f"column index {column} is out of range; the array has {self.width} columns")
        self.column = column
        self._raw: np.ndarray | None = None
        self._conv: np.ndarray | None = None
        self._fd = os.open(path, os.O_RDONLY)

    def read(self, start: int, stop: int) -> np.ndarray:
        """Samples ``start..stop-1``; the array is valid until the next read from this source.

        Reads go into one reused buffer: fresh multi-megabyte allocations on every read
        fragment the C heap and let the resident size creep up with the record length.
        """
        start = max(0, start)
        stop = min(stop, self.n_samples)
        if stop <= start:
            return np.empty(0)
        item = self.dtype.itemsize * self.width
        nbytes = (stop - start) * item
        if self._raw is None or self._raw.size < nbytes:
            self._raw = np.empty(max(nbytes, 1 << 21), dtype=np.uint8)
        view = self._raw[:nbytes]
        self._pread(view.data, start)
        arr = view.view(self.dtype)
        if self.width > 1:
            arr = arr.reshape(-1, self.width)[:, self.column]
        if arr.dtype == np.float64 and arr.flags.c_contiguous:
            return arr
        if self._conv is None or self._conv.size < arr.size:
            self._conv = np.empty(max(arr.size, 1 << 18))
        out = self._conv[: arr.size]
        out[:] = arr
        return out

    def read_into(self, start: int, stop: int, out: np.ndarray) -> None:
        """Samples ``start..stop-1`` into ``out`` (float64), read straight into it where the file
        holds one column of float64."""
        if not (self.dtype == np.float64 and self.width == 1 and out.dtype == np.float64 and out.flags.c_contiguous):
            out[: stop - start] = self.read(start, stop)
            return
        if stop > start:
            self._pread(out[: stop - start].data.cast("B"), start)

    def _pread(self, view: memoryview, start: int) -> None:
        """The file's bytes of the rows from ``start`` on into ``view``, all of them."""
        item = self.dtype.itemsize * self.width
        got = os.preadv(self._fd, [view], self.offset + start * item)
        if got != view.nbytes:
            raise InputError(f"{self.path}: file ends early (read {got} of {view.nbytes} bytes at sample {start})")

    def __del__(self) -> None:
        try:
            os.close(self._fd)
        except (OSError, AttributeError):
            pass


class ParquetSource(SegmentedSource):
    """Piecewise reads of one column of a Parquet file, a row group at a time."""

    def __init__(self, path: str, column: str) -> None:
        import pyarrow.parquet as pq

        self.path = path
        self.column = column
        self._file = pq.ParquetFile(path)
        meta = self._file.metadata
        sizes = [meta.row_group(i).num_rows for i in range(meta.num_row_groups)]
        super().__init__(sizes, self._row_group)

    def _row_group(self, g: int) -> np.ndarray:
        # one column: pyarrow's threads have nothing to share out (decoding 1e8 samples took 10 % longer with them)
        col = self._file.read_row_group(g, columns=[self.column], use_threads=False).column(0)
        return col.to_numpy(zero_copy_only=False).astype(np.float64, copy=False)


# --------------------------------------------------------------------------------------------
# Opening


def _sniff_text(path: str) -> None:
    opener = gzip.open if path.endswith(".gz") else open
    try:
        with opener(path, "rb") as fh:
            head = fh.read(4096)
    except (OSError, EOFError) as exc:
        raise _fail(path, f"cannot be read ({exc})") from None
    if not head.strip():
        raise _fail(path, "is empty")
    if b"\x00" in head:
        raise _fail(path, "is a binary file, not CSV/TSV text")
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        # a multi-byte character cut at the 4096-byte edge is fine
        if exc.start < len(head) - 4:
            raise _fail(path, "is not UTF-8 text") from None


@dataclass(frozen=True)
class _TextLayout:
    delimiter: str
    comment_lines: int
    header: bool


#: the longest line a text recording may have, characters: its first lines are read to learn its
#: layout, and a file with no line break for this long is not a table (it is never read whole)
MAX_LINE_CHARS = 1 << 20
TEXT_SUFFIXES = (".csv", ".tsv", ".txt", ".tab", ".csv.gz", ".tsv.gz", ".txt.gz", ".tab.gz", ".gz")


def _text_lines(path: str, count: int = 64) -> list[str]:
    opener = gzip.open if path.lower().endswith(".gz") else open
    lines: list[str] = []
    with opener(path, "rt", encoding="utf-8", errors="replace") as fh:
        while len(lines) < count:
            line = fh.readline(MAX_LINE_CHARS + 1)
            if not line:
                break
            if len(line) > MAX_LINE_CHARS:
                raise _fail(path, f"has a line longer than {MAX_LINE_CHARS} characters: not CSV/TSV text")
            lines.append(line.rstrip("\r\n"))
    return lines


def _is_number(text: str, decimal_comma: bool = False) -> bool:
    try:
        float(text.replace(",", ".") if decimal_comma else text)
    except ValueError:
        return False
    return True


def _text_layout(path: str) -> _TextLayout:
    """Delimiter (comma, tab, or semicolon as Excel writes in decimal-comma locales), leading
    ``#`` comment lines, and whether the first other line is a header or already data."""
    lines = _text_lines(path)
    comments = 0
    while comments < len(lines) and (lines[comments].startswith("#") or not lines[comments].strip()):
        comments += 1
    first = lines[comments] if comments < len(lines) else ""
    low = path.lower()
    if ".tsv" in low or ".tab" in low:
        delimiter = "\t"
    else:
        counts = {d: first.count(d) for d in (",", "\t", ";")}
        delimiter = max(counts, key=lambda d: (counts[d], d == ","))
    cells = [c.strip().strip('"') for c in first.split(delimiter)]
    header = not all(c and _is_number(c, delimiter == ";") for c in cells)
    return _TextLayout(delimiter, comments, header)


_RECORDING_HINT = "; give a recording file"


def list_rate_columns(path: str | os.PathLike, *, accelerometers: bool = False) -> list[str]:
    """The columns of a file whose names declare a rate unit (and with ``accelerometers`` an
    acceleration unit), in file order (none for .npy)."""
    path = os.fspath(path)
    low = path.lower()
    from gyrocompass.io import rosbags_input

    if rosbags_input.is_rosbag(path):
        try:
            return rosbags_input.rate_columns(path)
        except InputError:
            return []
    if os.path.exists(path) and not os.path.isdir(path):
        check_regular_file(path, path, hint=_RECORDING_HINT)  # (before a read that would wait on a pipe for ever)
    if low.endswith(".npy"):
        return []
    if low.endswith(".parquet"):
        import pyarrow.parquet as pq

        try:
            names = [f.name for f in pq.ParquetFile(path).schema_arrow]
        except Exception:
            return []
    elif low.endswith(".npz"):
        try:
            with np.load(path) as z:
                names = list(z.files)
        except Exception:
            return []
    elif not low.endswith(TEXT_SUFFIXES):
        return []  # open_recording names the format problem, without reading the file
    else:
        try:
            _sniff_text(path)  # 4 kB: a binary or empty file is refused before any line is read
            layout = _text_layout(path)
            lines = _text_lines(path, layout.comment_lines + 1)
        except (OSError, EOFError, UnicodeDecodeError, InputError):
            return []
        if not layout.header or len(lines) <= layout.comment_lines:
            return []
        names = [c.strip().strip('"') for c in lines[layout.comment_lines].split(layout.delimiter)]
    return [n for n in names if n.lower() not in TIME_COLUMN_SCALES
            and (units_from_name(n) is not None or (accelerometers and accel_units_from_name(n) is not None))]


def _numeric_column(path: str, table, name: str, *, decimal_comma: bool = False) -> np.ndarray:
    import pyarrow as pa
    import pyarrow.compute as pc

    col = table.column(name)
    if decimal_comma and pa.types.is_string(col.type):
        try:
            col = pc.cast(pc.replace_substring(col, ",", "."), pa.float64())
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
            pass  # named below, cell by cell
    if pa.types.is_integer(col.type) or pa.types.is_floating(col.type):
        arr = col.to_numpy(zero_copy_only=False)
        if col.null_count:
            bad = int(np.flatnonzero(np.isnan(arr.astype(float)))[0])
            raise _fail(path, f"column {name!r} has an empty cell at data row {bad + 1}")
        return arr.astype(np.float64, copy=False)
    if pa.types.is_null(col.type):
        raise _fail(path, f"column {name!r} is empty")
    # find the first cell that is not a number, to name it
    values = col.to_pylist()
    for i, v in enumerate(values):
        try:
            float(v.replace(",", ".") if decimal_comma and isinstance(v, str) else v)
        except (TypeError, ValueError):
            raise _fail(path, f"column {name!r} has a non-numeric cell at data row {i + 1}: {v!r}") from None
    return np.asarray(values, dtype=float)


def _open_text(path, column, units, rate_hz) -> Recording:
    import pyarrow as pa
    import pyarrow.csv as pcsv

    _sniff_text(path)
    layout = _text_layout(path)
    try:
        table = pcsv.read_csv(
            path,
            read_options=pcsv.ReadOptions(skip_rows=layout.comment_lines, autogenerate_column_names=not layout.header),
            parse_options=pcsv.ParseOptions(delimiter=layout.delimiter),
            # only an empty cell is missing: "nan" and "inf" stay numbers, for the analysis to name
            convert_options=pcsv.ConvertOptions(null_values=[""], strings_can_be_null=False),
        )
    except (pa.ArrowInvalid, OSError) as exc:
        message = str(exc).splitlines()[0]
        raise _fail(path, f"is not a well-formed table: {message}") from None
    if table.num_rows == 0:
        raise _fail(path, "has a header but no data rows")
    if not layout.header:
        table = table.rename_columns([f"column {i}" for i in range(table.num_columns)])
    names = list(table.column_names)
    name = _choose_column(path, names, column)
    unit = _resolve_units(path, name, units)
    values = _numeric_column(path, table, name, decimal_comma=layout.delimiter == ";")
    time = _time_report_from_table(path, table, names, name, rate_hz, decimal_comma=layout.delimiter == ";")
    return Recording(path, name, unit, ArraySource(values), time.rate_hz, time)


def _time_report_from_table(path, table, names, rate_column, rate_hz, *, decimal_comma=False) -> TimeReport:
    tname = _time_column(names, rate_column)
    if tname is None:
        return _declared_time(rate_hz, path)
    checker = _TimeChecker(path, tname)
    checker.feed(_numeric_column(path, table, tname, decimal_comma=decimal_comma))
    return checker.report(rate_hz)


def _open_npy(path, column, units, rate_hz) -> Recording:
    try:
        idx = 0 if column is None else int(column)
    except ValueError:
        raise _fail(path, f"a .npy file has no column names; --column must be an index, not {column!r}") from None
    try:
        src = NpySource(path, idx)
    except ValueError as exc:
        raise _fail(path, f"is not a valid .npy file ({exc})") from None
    if column is None and src.width > 1:
        raise _fail(path, f"holds {src.width} columns and names none: choose with --column (an index from 0 to "
                          f"{src.width - 1}, or several, comma-separated)")
    if units is None:
        raise _fail(path, f"a .npy file carries no unit: declare it with --units ({'|'.join(RATE_UNITS_TO_DEG_S)})")
    unit = _resolve_units(path, "", units)
    time = _declared_time(rate_hz, path)
    return Recording(path, f"column {idx}", unit, src, time.rate_hz, time)


def _open_npz(path, column, units, rate_hz) -> Recording:
    try:
        with np.load(path) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (ValueError, OSError, EOFError) as exc:
        raise _fail(path, f"is not a valid .npz file ({exc})") from None
    names = list(arrays)
    if not names:
        raise _fail(path, "holds no arrays")
    name = _choose_column(path, names, column)
    arr = np.asarray(arrays[name])
    if arr.ndim != 1 or arr.dtype.kind not in "fiu":
        raise _fail(path, f"array {name!r} must be a 1-D numeric array, got {arr.dtype} of shape {arr.shape}")
    unit = _resolve_units(path, name, units)
    tname = _time_column(names, name)
    if tname is None:
        time = _declared_time(rate_hz, path)
    else:
        checker = _TimeChecker(path, tname)
        checker.feed(arrays[tname])
        time = checker.report(rate_hz)
    return Recording(path, name, unit, ArraySource(arr.astype(np.float64)), time.rate_hz, time)


def _open_parquet(path, column, units, rate_hz) -> Recording:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise _fail(path, f"is not a readable Parquet file ({str(exc).splitlines()[0]})") from None
    names = [f.name for f in pf.schema_arrow]
    if SEGMENT_COLUMNS <= set(names):  # its time column interleaves the channels: not a recording
        raise _fail(path, "is one step of a session (its rows of every channel and phase together): give "
                          "the session's directory, whose dwells allan analyses")
    name = _choose_column(path, names, column)
    unit = _resolve_units(path, name, units)
    meta = {}
    raw = (pf.schema_arrow.metadata or {}).get(METADATA_KEY)
    if raw:
        try:
            meta = json.loads(raw)
        except ValueError:
            meta = {}
    ftype = pf.schema_arrow.field(name).type
    if not (pa.types.is_integer(ftype) or pa.types.is_floating(ftype)):
        raise _fail(path, f"column {name!r} holds {ftype}, not numbers")
    src = ParquetSource(path, name)
    if src.n_samples == 0:
        raise _fail(path, "has no rows")
    tname = _time_column(names, name)
    if tname is None:
        time = _declared_time(rate_hz, path)
    else:
        checker = _TimeChecker(path, tname)
        for batch in pf.iter_batches(columns=[tname], batch_size=1 << 20):
            checker.feed(batch.column(0).to_numpy(zero_copy_only=False))
        time = checker.report(rate_hz)
    return Recording(path, name, unit, src, time.rate_hz, time, meta)


#: The columns that make a Parquet file a session's segment (``segments/NNNNNN.parquet``: the rows
#: of one step, every channel and phase together): a recording's, with the phase and channel of
#: each row (:data:`~gyrocompass.core.records.samples.STEP_COLUMNS`)
SEGMENT_COLUMNS = frozenset({name for name, _ in RECORDING_COLUMNS} | {"phase", "channel"})


def open_recording(
    path: str | os.PathLike,
    *,
    column: str | int | None = None,
    units: str | None = None,
    rate_hz: float | None = None,
) -> Recording:
    """Open one rate channel of a recording.

    Parameters
    ----------
    path : path
        ``.csv``, ``.tsv``, ``.txt`` (optionally ``.gz``), ``.npy``, ``.npz`` or ``.parquet``.
    column : str or int, optional
        Column name or index; by default the one column whose name declares a rate unit.
    units : str, optional
        ``deg/s``, ``rad/s``, ``deg/h`` or ``mdeg/s``; by default from the column-name suffix.
    rate_hz : float, optional
        Sampling rate, Hz; required where there is no time column, and overrides the time stamps'
        rate otherwise (a disagreement is reported).

    Raises
    ------
    InputError
        With one line naming the file and the problem.
    """
    p = str(path)
    rate_hz = _check_rate(rate_hz)
    if not Path(p).exists():
        raise InputError(f"{p}: no such file")
    from gyrocompass.io import rosbags_input

    if rosbags_input.is_rosbag(p):
        return _open_rosbag(p, column, units, rate_hz)
    if Path(p).is_dir():
        raise InputError(f"{p}: is a directory, not a recording")
    # the analysis reads a recording more than once and must know its length: no device or pipe
    check_regular_file(p, p, hint=_RECORDING_HINT)
    if Path(p).stat().st_size == 0:
        raise InputError(f"{p}: is empty")
    low = p.lower()
    if low.endswith(".npy"):
        return _open_npy(p, column, units, rate_hz)
    if low.endswith(".npz"):
        return _open_npz(p, column, units, rate_hz)
    if low.endswith((".parquet", ".pq")):
        return _open_parquet(p, column, units, rate_hz)
    if low.endswith(TEXT_SUFFIXES):
        return _open_text(p, column, units, rate_hz)
    raise InputError(f"{p}: unknown format; use .csv, .tsv, .txt (optionally .gz), .npy, .npz, .parquet or a ROS bag")


def _open_rosbag(path, column, units, rate_hz) -> Recording:
    from gyrocompass.io import rosbags_input

    names = rosbags_input.rate_columns(path)
    if not names:
        raise _fail(path, "holds no sensor_msgs/Imu topic")
    name = _choose_column(path, names, column)
    unit = _resolve_units(path, name, units)
    stamps, values = rosbags_input.read_rates(path, name)
    checker = _TimeChecker(path, "time_ns")
    checker.name = "header.stamp"
    checker.feed(stamps)
    time = checker.report(rate_hz)
    return Recording(path, name, unit, ArraySource(values), time.rate_hz, time)


#: A piece shorter than this many samples is left out of a split (and listed as such).
MIN_PIECE_SAMPLES = 100


def recording_pieces(rec: Recording, *, start_s: float = 0.0, end_s: float | None = None,
                     split_gaps: bool = False) -> tuple[list[Recording], list[tuple[int, int]]]:
    """The recording itself, or its window ``start_s .. end_s`` (counted in samples from the
    first), or the pieces between its time column's gaps within the window; and the pieces
    left out for holding fewer than :data:`MIN_PIECE_SAMPLES` samples (first and last index).

    Raises
    ------
    ValueError
        If the window holds no samples, or no piece is long enough.
    """
    from dataclasses import replace

    from gyrocompass.core.records.sources import SliceSource

    n = rec.n_samples
    if start_s == 0.0 and end_s is None and not split_gaps:
        return [rec], []
    lo = int(round(start_s * rec.rate_hz))
    hi = n if end_s is None else min(n, int(round(end_s * rec.rate_hz)))
    if lo >= n or hi - lo < 4:
        raise ValueError(f"the window holds no samples of its {n / rec.rate_hz:g} s")
    cuts = [lo] + ([g + 1 for g in rec.time.gap_after if lo < g + 1 < hi] if split_gaps else []) + [hi]
    if cuts == [0, n]:
        return [rec], []
    kept, skipped = [], []
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a < MIN_PIECE_SAMPLES:
            skipped.append((a, b))
            continue
        # a piece between gaps has none; a window alone keeps the record's report (its gaps may lie inside)
        time = (replace(rec.time, n_gaps=0, largest_gap_s=0.0, first_gap_at_s=None, gap_after=(), uniform=True)
                if split_gaps else rec.time)
        label = f"{rec.column} [samples {a}-{b}, t = {a / rec.rate_hz:g}-{b / rec.rate_hz:g} s]"
        kept.append(replace(rec, source=SliceSource(rec.source, a, b), column=label, time=time))
    if not kept:
        raise ValueError(f"no piece between the gaps holds {MIN_PIECE_SAMPLES} samples")
    return kept, skipped
