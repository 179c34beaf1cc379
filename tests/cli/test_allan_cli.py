import json
import math

import numpy as np
import pytest

from gyrocompass.cli.main import main
from tamper import fed_pipe


@pytest.fixture
def csv_file(tmp_path):
    rng = np.random.default_rng(0)
    p = tmp_path / "gyro.csv"
    y = 0.05 * rng.normal(size=20_000) + 0.4
    with open(p, "w") as fh:
        fh.write("time_s,rate_deg_s\n")
        for i, v in enumerate(y):
            fh.write(f"{i / 100:.2f},{v:.6f}\n")
    return p


# WGS84 Earth rotation rate, 7.292115e-5 rad/s, in deg/s: the reference for the verdicts below
EARTH_RATE_DEG_S = np.degrees(7.292115e-5)


def test_json_output_has_the_documented_keys(csv_file, capsys, tmp_path, saved_figures):
    png = tmp_path / "a.png"
    code = main(["allan", str(csv_file), "--deviation", "oadev,mdev", "--latitude", "61.449", "--json", "--plot", str(png)])
    assert code == 0
    (doc,) = json.loads(capsys.readouterr().out)
    for key in ("input", "rate_hz", "units", "taus_s", "oadev", "oadev_ci", "mdev", "mdev_ci", "noise", "verdict"):
        assert key in doc
    assert doc["rate_hz"] == pytest.approx(100.0)
    assert len(doc["oadev"]) == len(doc["taus_s"]) == len(doc["oadev_ci"])
    lo, hi = doc["oadev_ci"][3]
    assert lo < doc["oadev"][3] < hi
    # white noise of 0.05 deg/s per sample at 100 Hz: N = 0.05 / sqrt(100) deg/sqrt(s)
    assert doc["noise"]["arw_deg_rth"] == pytest.approx(0.05 / np.sqrt(100) * 60, rel=0.1)
    # 200 s of it cannot reach a tenth of the observable Earth rate (section 3.1's criterion):
    # white noise alone is 0.05 / sqrt(100 tau) deg/s, above 2e-4 deg/s for every tau <= 200 s
    a = EARTH_RATE_DEG_S * np.cos(np.radians(61.449))
    assert min(doc["oadev"]) > a / 10
    assert doc["verdict"]["can_gyrocompass"] is False
    # the plot shows the OADEV that the JSON reports, in deg/s against tau in s, and the Earth rate
    (fig,) = saved_figures
    ax, resid = fig["axes"]
    assert ax["xscale"] == ax["yscale"] == "log"
    # the residual panel: the fit's misfit at its taus, in interval half-widths
    assert "interval half-widths" in resid["ylabel"]
    (xy,) = [v for k, v in resid["lines"].items() if k.startswith("gyro.csv")]
    assert set(np.round(xy[0], 9)) <= set(np.round(doc["taus_s"], 9))
    assert np.max(np.abs(xy[1])) == pytest.approx(doc["noise"]["misfit_max_sd"])
    assert "(s)" in ax["xlabel"] and "deg/s" in ax["ylabel"]
    (oadev_line,) = [xy for label, xy in ax["lines"].items() if label.endswith("OADEV")]
    np.testing.assert_allclose(oadev_line[0], doc["taus_s"], rtol=1e-12)
    np.testing.assert_allclose(oadev_line[1], doc["oadev"], rtol=1e-12)
    (earth,) = [xy for label, xy in ax["lines"].items() if label.startswith("observable Earth rate")]
    assert np.all(earth[1] == pytest.approx(a, rel=1e-4))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_quiet_gyro_can_gyrocompass(tmp_path, capsys):
    # 0.0005 deg/s per sample at 100 Hz: below a tenth of the Earth rate from tau = 0.07 s on
    rng = np.random.default_rng(1)
    p = tmp_path / "quiet.csv"
    p.write_text("rate_deg_s\n" + "".join(f"{v:.8f}\n" for v in 0.0005 * rng.normal(size=20_000)))
    assert main(["allan", str(p), "--rate", "100", "--latitude", "61.449", "--json"]) == 0
    (doc,) = json.loads(capsys.readouterr().out)
    a = EARTH_RATE_DEG_S * np.cos(np.radians(61.449))
    assert min(doc["oadev"]) < a / 10
    assert doc["verdict"]["can_gyrocompass"] is True


def test_several_inputs_give_a_list(csv_file, capsys):
    assert main(["allan", str(csv_file), str(csv_file), "--json", "--taus", "1,10"]) == 0
    docs = json.loads(capsys.readouterr().out)
    assert isinstance(docs, list) and len(docs) == 2
    assert docs[0]["taus_s"] == [1.0, 10.0]


def test_table_output(csv_file, capsys):
    assert main(["allan", str(csv_file), "--latitude", "45"]) == 0
    out = capsys.readouterr().out
    assert "OADEV (deg/s)" in out and "verdict at latitude 45" in out and "angle random walk (deg/sqrt(h))" in out


@pytest.mark.parametrize(
    "args,match",
    [
        (["--latitude", "95"], "outside [-90, 90]"),
        (["--latitude", "90"], "pole"),
        (["--units", "knots"], "unit 'knots' is not a rate unit"),
        (["--rate", "0"], "sampling rate 0.0 Hz must be finite and > 0"),
        (["--rate", "50"], "--rate 50 Hz contradicts the time column 'time_s'"),
        (["--units", "rad/s"], "--units rad/s contradicts column 'rate_deg_s'"),
        (["--deviation", "bogus"], "unknown bogus"),
        (["--taus", "100000"], "needs at least"),
        (["--column", "nope"], "no column named"),
        (["--confidence", "1.5"], "--confidence"),
        (["--plot", "x.txt"], "name the file .png, .pdf or .svg"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(csv_file, capsys, args, match):
    assert main(["allan", str(csv_file), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_missing_nan_and_binary_files(tmp_path, capsys):
    assert main(["allan", str(tmp_path / "none.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    p = tmp_path / "nan.csv"
    p.write_text("time_s,rate_deg_s\n" + "".join(f"{i},{'nan' if i == 40 else 0.1 * (i % 7)}\n" for i in range(200)))
    assert main(["allan", str(p)]) == 2
    err = capsys.readouterr().err
    assert "sample 40" in err and "NaN" in err
    b = tmp_path / "bin.csv"
    b.write_bytes(bytes(range(256)) * 4)
    assert main(["allan", str(b)]) == 2
    assert "binary" in capsys.readouterr().err


def test_too_few_samples(tmp_path, capsys):
    p = tmp_path / "short.csv"
    p.write_text("time_s,rate_deg_s\n0,1\n1,2\n2,3\n")
    assert main(["allan", str(p)]) == 2
    assert "at least 4 are needed" in capsys.readouterr().err


def test_phase_input_is_differenced(tmp_path, capsys):
    rng = np.random.default_rng(3)
    rate = 0.05 * rng.normal(size=20_000)
    angle = np.concatenate(([0.0], np.cumsum(rate) / 100.0))
    for name, col in (("r.csv", rate), ("p.csv", angle)):
        with open(tmp_path / name, "w") as fh:
            fh.write("x_deg_s\n")
            fh.writelines(f"{v:.12e}\n" for v in col)
    assert main(["allan", str(tmp_path / "r.csv"), "--rate", "100", "--json"]) == 0
    (a,) = json.loads(capsys.readouterr().out)
    assert main(["allan", str(tmp_path / "p.csv"), "--rate", "100", "--input", "phase", "--json"]) == 0
    (b,) = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(b["oadev"], a["oadev"], rtol=1e-6)


def test_usage_errors_and_unwritable_outputs_are_one_line(tmp_path, capsys, csv_file):
    assert main(["allan", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "is a directory" in err and len(err.splitlines()) == 1
    assert main(["allan", str(csv_file), "--plot", "/proc/no/such/dir/a.png"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("gyrocompass: error:") and len(err.splitlines()) == 1


def test_five_deviations_in_one_plot(csv_file, capsys, tmp_path, saved_figures):
    # each deviation its own colour; the table is printed before the plot is drawn
    assert main(["allan", str(csv_file), "--deviation", "oadev,adev,mdev,hdev,ohdev", "--plot", str(tmp_path / "f.png")]) == 0
    assert "OHDEV (deg/s)" in capsys.readouterr().out
    (fig,) = saved_figures
    labels = [k for k in fig["axes"][0]["lines"] if k.split()[-1] in {"OADEV", "ADEV", "MDEV", "HDEV", "OHDEV"}]
    assert len(labels) == 5


def test_a_stuck_gyro_is_refused_and_a_stuck_stretch_flagged(tmp_path, capsys):
    stuck = tmp_path / "stuck.csv"
    stuck.write_text("rate_deg_s\n" + "0.25\n" * 5000)
    for extra in ([], ["--latitude", "45"]):
        assert main(["allan", str(stuck), "--rate", "100", *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert "never changes" in err and "5000 samples are 0.25 deg/s" in err and len(err.splitlines()) == 1
    # 30 s of one value inside 200 s of noise: analysed, with a warning that names where
    rng = np.random.default_rng(1)
    y = np.round(0.05 * rng.normal(size=20_000), 5)
    y[5000:8000] = 0.3
    part = tmp_path / "part.csv"
    part.write_text("rate_deg_s\n" + "".join(f"{v}\n" for v in y))
    assert main(["allan", str(part), "--rate", "100", "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)[0]["outliers"]["longest_identical_run"] == 3000
    assert "15.0 % of the samples lie in runs of 1000 or more identical values" in out.err and "from t = 50 s" in out.err


def test_three_gyro_axes_in_one_call(tmp_path, capsys):
    # x, y and z with different white noise: one analysis each, in file order, each its own ARW
    rng = np.random.default_rng(2)
    sd = {"x": 0.01, "y": 0.02, "z": 0.04}
    data = {k: v * rng.normal(size=30_000) for k, v in sd.items()}
    p = tmp_path / "imu.csv"
    with open(p, "w") as fh:
        fh.write("time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s,accel_z_g\n")
        fh.writelines(f"{i / 100:.2f},{data['x'][i]:.6f},{data['y'][i]:.6f},{data['z'][i]:.6f},1.0\n" for i in range(30_000))
    assert main(["allan", str(p), "--json"]) == 0
    docs = json.loads(capsys.readouterr().out)
    assert [d["column"] for d in docs] == ["gyro_x_deg_s", "gyro_y_deg_s", "gyro_z_deg_s"]
    for d, axis in zip(docs, "xyz"):
        assert d["noise"]["arw_deg_rth"] == pytest.approx(sd[axis] / np.sqrt(100) * 60, rel=0.1)
    assert main(["allan", str(p), "--column", "gyro_z_deg_s,gyro_x_deg_s", "--json"]) == 0
    assert [d["column"] for d in json.loads(capsys.readouterr().out)] == ["gyro_z_deg_s", "gyro_x_deg_s"]


def test_no_progress_display_off_a_terminal_or_with_quiet(monkeypatch):
    # the bar is made only on a terminal and without --quiet: a log or a pipe gets no "\r" updates
    import io

    from gyrocompass.cli import progress

    made = []
    monkeypatch.setattr("tqdm.tqdm", lambda *a, **k: made.append(k) or _Bar())

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    for stderr, quiet, shown in ((io.StringIO(), False, False), (Terminal(), True, False), (Terminal(), False, True)):
        monkeypatch.setattr(progress.sys, "stderr", stderr)
        monkeypatch.setattr(progress, "command_context", lambda q=quiet: progress.CommandContext([], q))
        made.clear()
        with progress.progress_bar(3000, "x", per_unit=3.0) as tick:
            tick(3000)
        assert bool(made) == shown
        if shown:
            assert made[0]["total"] == 3000 and _Bar.last == 1000.0  # three passes count as one sample
    # --quiet is an option of the command itself
    assert main(["--quiet", "sensors", "list"]) == 0


class _Bar:
    last = 0.0

    def update(self, k):
        _Bar.last = k

    def close(self):
        pass


def test_the_deviation_table_as_csv(csv_file, tmp_path, capsys):
    import csv

    out = tmp_path / "table.csv"
    assert main(["allan", str(csv_file), "--deviation", "oadev,tdev", "--csv", str(out), "--json"]) == 0
    (doc,) = json.loads(capsys.readouterr().out)
    rows = list(csv.DictReader(open(out, newline="")))
    assert len(rows) == len(doc["taus_s"])
    for row, tau, dev, (lo, hi) in zip(rows, doc["taus_s"], doc["oadev"], doc["oadev_ci"]):
        assert float(row["tau_s"]) == tau and float(row["oadev"]) == dev
        assert float(row["oadev_ci_low"]) == lo and float(row["oadev_ci_high"]) == hi
        assert row["oadev_units"] == "deg/s" and row["tdev_units"] == "deg"


def test_a_window_skips_the_warm_up_and_gaps_split_the_record(tmp_path, capsys):
    # 300 s, a 100-s gap, 300 s more; the first 30 s warm up (a bias decaying by 0.5 deg/s)
    rng = np.random.default_rng(0)
    t = np.r_[np.arange(0, 300, 0.01), np.arange(400, 700, 0.01)]
    y = 0.02 * rng.normal(size=t.size)
    y[:3000] += np.linspace(0.5, 0.0, 3000)
    p = tmp_path / "gap.csv"
    with open(p, "w") as fh:
        fh.write("time_s,rate_deg_s\n")
        fh.writelines(f"{a:.2f},{b:.6f}\n" for a, b in zip(t, y))
    assert main(["allan", str(p), "--split-gaps", "--json"]) == 0
    pieces = json.loads(capsys.readouterr().out)
    assert [d["n_samples"] for d in pieces] == [30000, 30000] and all(d["time"]["n_gaps"] == 0 for d in pieces)
    assert main(["allan", str(p), "--window", "30s:300s", "--json"]) == 0
    (doc,) = json.loads(capsys.readouterr().out)
    assert doc["n_samples"] == 27000 and doc["mean_rate"] == pytest.approx(y[3000:30000].mean(), abs=1e-6)
    # the warm-up's ramp dominates the whole record's long taus; without it the curve is white noise's
    assert doc["oadev"][-1] < 0.02 / np.sqrt(100 * doc["taus_s"][-1]) * 2
    for bad, match in ((["--window", "5s:2s"], "its end must come after its start"),
                       (["--window", "2h:"], "holds no samples")):
        assert main(["allan", str(p), *bad]) == 2
        assert match in capsys.readouterr().err


def test_gyro_and_accelerometer_axes_in_one_call(tmp_path, capsys):
    # an accelerometer channel of 0.002 g white noise per sample at 100 Hz: N = 0.002 g / sqrt(100)
    # in m/s^2/sqrt(Hz), a velocity random walk of N x 60 m/s/sqrt(h)
    import yaml

    rng = np.random.default_rng(0)
    g, a = 0.01 * rng.normal(size=50_000), 0.002 * rng.normal(size=50_000)
    p = tmp_path / "imu.csv"
    with open(p, "w") as fh:
        fh.write("time_s,gyro_x_deg_s,accel_x_g\n")
        fh.writelines(f"{i / 100:.2f},{g[i]:.6f},{1 + a[i]:.7f}\n" for i in range(50_000))
    assert main(["allan", str(p), "--json"]) == 0  # by default the gyro columns only
    assert [d["column"] for d in json.loads(capsys.readouterr().out)] == ["gyro_x_deg_s"]
    out_yaml = tmp_path / "imu.yaml"
    assert main(["allan", str(p), "--column", "all", "--latitude", "45", "--kalibr", str(out_yaml), "--json"]) == 0
    cap = capsys.readouterr()
    gyro, accel = json.loads(cap.out)
    assert accel["units"] == "g" and accel["verdict"] is None and "no gyrocompassing verdict" in cap.err
    n_si = 0.002 * 9.80665 / 10
    assert accel["noise"]["vrw_m_s_rth"] == pytest.approx(n_si * 60, rel=0.05)
    assert "arw_deg_rth" not in accel["noise"] and gyro["verdict"] is not None
    doc = yaml.safe_load(out_yaml.read_text())
    assert doc["accelerometer_noise_density"] == pytest.approx(n_si, rel=0.05)
    assert doc["gyroscope_noise_density"] == pytest.approx(np.radians(0.01 / 10), rel=0.05)
    assert main(["allan", str(p), "--column", "all", "--plot", str(tmp_path / "x.png")]) == 2
    assert "leave the accelerometer columns out" in capsys.readouterr().err


#: ``python -m gyrocompass`` that writes its own peak resident memory (VmHWM, kB) at exit to the
#: file $PEAK_FILE.  Not the rusage of the child: Linux carries the RSS from before the exec
#: (the test worker's, hundreds of MB) into a child's ru_maxrss.
_PEAK_WRAPPER = """
import atexit, os, runpy, sys
def _peak():
    with open("/proc/self/status") as f:
        hwm = next(line for line in f if line.startswith("VmHWM:"))
    with open(os.environ["PEAK_FILE"], "w") as out:
        out.write(hwm.split()[1])
atexit.register(_peak)
sys.argv = ["gyrocompass", *sys.argv[1:]]
runpy.run_module("gyrocompass", run_name="__main__")
"""


def _allan_bounded(path, *extra):
    """``gyrocompass allan PATH`` in a process of its own: (exit code, stderr, its peak resident
    memory in MB, s)."""
    import os
    import subprocess
    import sys
    import time

    peak_file = path.with_name(path.name + ".peak")
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", _PEAK_WRAPPER, "allan", str(path), *extra], capture_output=True,
                       text=True, timeout=120, env={**os.environ, "PEAK_FILE": str(peak_file)})
    took = time.monotonic() - t0
    return r.returncode, r.stderr.strip(), int(peak_file.read_text()) / 1024, took


@pytest.mark.parametrize("name,size,fill,match", [
    ("sparse.bin", 2 << 30, None, "unknown format"),        # 2 GB of holes, no extension we read
    ("zeros.csv", 2 << 30, None, "binary file"),           # 2 GB of NUL bytes named .csv
    ("one-line.csv", 64 << 20, b"7", "line longer than"),  # 64 MB of digits and no line break
])
def test_a_huge_or_binary_file_is_refused_in_bounded_memory_and_time(tmp_path, name, size, fill, match):
    """These were read whole before any check (a 2-GB sparse file was OOM-killed at 18 GB)."""
    path = tmp_path / name
    with open(path, "wb") as fh:
        if fill is None:
            fh.truncate(size)  # sparse: no disk used
        else:
            chunk = fill * (1 << 20)
            for _ in range(size >> 20):
                fh.write(chunk)
    code, err, peak_mb, took = _allan_bounded(path, "--rate", "100")
    assert code == 2 and match in err and len(err.splitlines()) == 1, err
    # what a user accepts for a refusal: seconds, and the memory of the program itself
    assert took < 30 and peak_mb < 600, (took, peak_mb)


def test_a_device_or_a_named_pipe_is_refused_at_once(tmp_path, capsys):
    """A named pipe called .csv was waited on for ever (its first line read before any check), and
    /dev/zero, an endless stream of zeros, was said to be "empty"."""
    with fed_pipe(tmp_path / "rates.csv", b"time_s,rate_deg_s\n0,1\n0.01,2\n") as pipe:
        codes = [main(["allan", str(path), "--rate", "100", "--units", "deg/s"]) for path in (pipe, "/dev/zero")]
    err = capsys.readouterr().err.strip().splitlines()
    assert codes == [2, 2] and len(err) == 2 and all("is not a regular file" in e for e in err), err


def test_rates_that_overflow_are_one_line_and_no_numpy_warning(tmp_path, capsys):
    rec = tmp_path / "big.csv"
    rec.write_text("rate_deg_s\n" + "1e308\n" * 200)
    assert main(["allan", str(rec), "--rate", "10"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "overflow a float64 when integrated" in err, err


def test_kalibr_writes_the_bound_of_a_random_walk_the_record_does_not_show(tmp_path):
    """White noise only: the record has no +1/2 slope, and the fit pinned the walk near zero
    (8.2e-15 written as if measured).  The YAML now gives the upper bound the fit supports, said
    so: a bound a filter can use, above zero and above what the white noise alone would hide."""
    rng = np.random.default_rng(3)
    y = 0.01 * rng.normal(size=50_000)
    p = tmp_path / "white.csv"
    with open(p, "w") as fh:
        fh.write("time_s,gyro_x_deg_s\n")
        fh.writelines(f"{i / 100:.2f},{v:.6f}\n" for i, v in enumerate(y))
    out = tmp_path / "imu.yaml"
    assert main(["allan", str(p), "--kalibr", str(out)]) == 0
    text = out.read_text()
    assert "not detected: the upper bound the weighted fit supports" in text
    walk = float(text.split("gyroscope_random_walk:")[1].split()[0])
    # the white noise's own Allan deviation at the record's longest tau, as a random walk would
    # reach it there (K = sigma(tau) sqrt(3 / tau)), in rad/s^2/sqrt(Hz): the bound lies near or above
    tau = 500.0 / 9
    sigma = 0.01 / math.sqrt(100 * tau)
    assert walk > 0.1 * math.radians(sigma * math.sqrt(3 / tau)), walk


def test_rates_and_taus_are_given_to_the_digits_they_are_known(tmp_path, capsys):
    """Epoch time stamps in ms steps (float64 resolves 0.24 us at 1.7e9 s) gave rate_hz and taus
    to 18 digits (0.000999927520753622 s), of which the last eight are the stamps' rounding."""
    rng = np.random.default_rng(4)
    p = tmp_path / "k.csv"
    with open(p, "w") as fh:
        fh.write("time_s,rate_deg_s\n")
        fh.writelines(f"{1_700_000_000 + i * 0.001:.3f},{v:.6f}\n" for i, v in enumerate(0.01 * rng.normal(size=5000)))
    assert main(["allan", str(p), "--json", "--csv", str(tmp_path / "t.csv")]) == 0
    doc = json.loads(capsys.readouterr().out)[0]
    assert doc["rate_hz"] == pytest.approx(1000.0, rel=1e-3)
    def digits(text):  # significant digits of a number as written
        mantissa = str(text).lower().split("e")[0].replace("-", "").replace(".", "")
        return len(mantissa.lstrip("0"))

    assert all(digits(repr(t)) <= 10 for t in [doc["rate_hz"], *doc["taus_s"]]), doc["taus_s"][:3]
    rows = (tmp_path / "t.csv").read_text().splitlines()[1:]
    assert digits(rows[0].split(",")[3]) <= 10


def test_a_characterize_session_is_analysed_from_its_dwells_and_other_sessions_are_refused(tmp_path, capsys):
    import pyarrow.parquet as pq

    from gyrocompass.core.records.samples import CHANNEL_RATE, PHASE_DWELL

    d = tmp_path / "c"
    assert main(["--quiet", "run", "characterize", "--sensor", "adis16495", "--rate", "100", "--duration", "20min",
                 "--seed", "2", "--session", str(d)]) == 0
    capsys.readouterr()
    # the dwells' gyro rows, counted from the segments as the README's schema describes them
    n = 0
    for seg in sorted((d / "segments").glob("*.parquet")):
        t = pq.read_table(seg, columns=["channel", "phase"]).to_pydict()
        n += sum(c == CHANNEL_RATE and p == PHASE_DWELL for c, p in zip(t["channel"], t["phase"]))
    assert len(list((d / "segments").glob("*.parquet"))) >= 2 and n > 100_000  # every step's, not one segment's
    assert main(["allan", str(d), "--json"]) == 0
    (doc,) = json.loads(capsys.readouterr().out)
    assert doc["n_samples"] == n and doc["rate_hz"] == 100.0 and doc["units"] == "deg/s"
    # the preset's angle random walk (0.09 deg/sqrt(h), its data sheet's) read back from the session
    assert doc["noise"]["arw_deg_rth"] == pytest.approx(0.09, rel=0.1)
    # the very curve the session's own analysis gives
    assert main(["replay", str(d), "--json"]) == 0
    replayed = json.loads(capsys.readouterr().out)["allan"]
    assert np.allclose(replayed["oadev"], doc["oadev"], rtol=1e-12, atol=0)
    # a session that turned is not one static record; a segment alone is not a recording
    s = tmp_path / "s"
    assert main(["--quiet", "run", "seek", "--rate", "10", "--duration", "1h", "--session", str(s)]) == 0
    capsys.readouterr()
    for args, match in (([str(s)], "dwelt at"), ([str(d / "segments" / "000000.parquet")], "give the session's directory"),
                        ([str(d), "--rate", "100"], "leave --column, --units, --rate and --input out")):
        assert main(["allan", *args]) == 2
        err = [line for line in capsys.readouterr().err.strip().splitlines() if "warning" not in line]
        assert len(err) == 1 and match in err[0], err


def test_calls_in_one_process_leave_the_switch_interval_as_they_found_it(tmp_path, capsys, monkeypatch):
    # the start-up shortens the interpreter's switch interval while its work runs beside the
    # analysis (analysis/allan_analysis.start_analyses); calls that overlap that work (here imports made slow), or follow
    # one another, give it back
    import importlib
    import sys
    import threading
    import time

    real = importlib.import_module

    def slow_import(name, package=None):
        if name.startswith("scipy"):  # (the start-up's imports only)
            time.sleep(0.5)
        return real(name, package)

    monkeypatch.setattr(importlib, "import_module", slow_import)
    path = tmp_path / "rate_deg_s.npy"
    np.save(path, 0.05 * np.random.default_rng(3).normal(size=5000))
    before = sys.getswitchinterval()
    for _ in range(3):
        assert main(["allan", str(path), "--rate", "100", "--units", "deg/s", "--json"]) == 0
    deadline = time.monotonic() + 30.0
    while any(t.name == "imports beside the pass" for t in threading.enumerate()) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert sys.getswitchinterval() == before
    capsys.readouterr()
