"""The HTML report reads as a result: warnings first, figures with units and sensible digits,
how the run was made, and a resume hint for a session that did not complete."""

import json
import os
import re
from html.parser import HTMLParser

from gyrocompass.cli.main import main


class _Doc(HTMLParser):
    """The report's headings, warning boxes and table rows, in document order."""

    def __init__(self):
        super().__init__()
        self.items, self._tag, self._cells, self._text = [], None, None, ""

    def handle_starttag(self, tag, attrs):
        if tag == "div" and ("class", "warn") in attrs:
            self._tag, self._text = "warn", ""
        elif tag in ("h1", "h2"):
            self._tag, self._text = tag, ""
        elif tag == "tr":
            self._cells = []
        elif tag in ("th", "td") and self._cells is not None:
            self._tag, self._text = "cell", ""

    def handle_endtag(self, tag):
        if self._tag == "warn" and tag == "div" or self._tag in ("h1", "h2") and tag == self._tag:
            self.items.append((self._tag, self._text.strip()))
            self._tag = None
        elif self._tag == "cell" and tag in ("th", "td"):
            self._cells.append(self._text.strip())
            self._tag = None
        elif tag == "tr" and self._cells is not None:
            self.items.append(("row", tuple(self._cells)))
            self._cells = None

    def handle_data(self, data):
        if self._tag:
            self._text += data


def _report(tmp_path, session):
    out = tmp_path / f"{session.name}.html"
    assert main(["report", str(session), "--out", str(out)]) == 0
    doc = _Doc()
    doc.feed(out.read_text())
    return doc.items, out.read_text()


def _seek_and_report(tmp_path, capsys, duration):
    """A simulated seek (20 Hz, 3-min dwells, seed 3) and its report: (result, items, rows, text)."""
    s = tmp_path / "seek"
    assert main(["run", "seek", "--rate", "20", "--duration", duration, "--dwell", "3min", "--seed", "3",
                 "--session", str(s), "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    items, text = _report(tmp_path, s)
    return res, items, {r[1][0]: r[1][1:] for r in items if r[0] == "row"}, text


def test_a_seek_report(tmp_path, capsys):
    res, items, rows, text = _seek_and_report(tmp_path, capsys, "1h")
    # the result with its unit and two decimals, not a 16-digit float or raw JSON
    assert rows["heading of the stage zero"] == (f"{res['heading_deg']:.2f}", "deg")
    assert rows["heading 2-sigma"] == (f"{res['heading_two_sigma_deg']:.2f}", "deg")
    assert rows["error against the truth"] == (f"{res['error_deg']:.2f}", "deg")
    assert not re.search(r"\d\.\d{9,}", text.split("<h2>Figures")[0]) and "{&quot;" not in text
    # how it was run
    assert rows["latitude"] == ("61.4490", "deg") and rows["gyro sample rate"] == ("20", "Hz")
    assert rows["seed"] == ("3", "") and rows["estimator"] == ("best", "") and rows["prior"][0] == "stated"
    assert rows["software"][0].startswith("gyrocompass 0.") and "run seek --rate 20" in rows["command line"][0]
    # the figure against the simulated truth says so; dwell means and the raw rate are there
    assert "against the simulated true heading" in text and "Dwell means" in text and "recorded rate" in text
    assert "the refits side by side" in text and "innovations: a running mean" in text
    assert [i for i in items if i[0] == "warn"] == []


def test_warnings_come_first_and_an_interrupted_session_says_how_to_resume(tmp_path, capsys):
    import os
    import signal
    import subprocess
    import sys
    import time

    s = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", "run", "seek", "--rate", "1000", "--duration", "3h",
                             "--dwell", "3min", "--session", str(s)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    deadline = time.time() + 60
    while time.time() < deadline and not (s / "segments" / "000003.parquet").exists():
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM
    items, _ = _report(tmp_path, s)
    kinds = [k for k, _ in items]
    first_warn = kinds.index("warn")
    assert first_warn < kinds.index("h2")  # before the result
    warning = items[first_warn][1]
    assert "ended interrupted" in warning and f"gyrocompass resume {s}" in warning


def test_a_runs_json_beside_the_report_is_never_overwritten(tmp_path, capsys):
    """``run --json > a.json`` then ``report --out a.html``: the run's output has session and
    protocol keys too, and was taken for the report's own summary and overwritten."""
    s = tmp_path / "seek"
    assert main(["run", "seek", "--rate", "20", "--duration", "20min", "--dwell", "2min", "--seed", "3",
                 "--session", str(s), "--json"]) == 0
    (tmp_path / "a.json").write_text(capsys.readouterr().out.strip().splitlines()[-1])
    before = (tmp_path / "a.json").read_bytes()
    assert main(["report", str(s), "--out", str(tmp_path / "a.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert "is not a gyrocompass report's" in err and len(err.splitlines()) == 1
    assert (tmp_path / "a.json").read_bytes() == before and not (tmp_path / "a.html").exists()
    # the report's own summary is its own: written again without a word
    assert main(["report", str(s), "--out", str(tmp_path / "b.html")]) == 0
    assert json.loads((tmp_path / "b.json").read_text())["generator"] == "gyrocompass report"
    assert main(["report", str(s), "--out", str(tmp_path / "b.html")]) == 0
    # an --out that is a named pipe is no report of ours, said at once (it was read whole: for ever)
    os.mkfifo(tmp_path / "p.html")
    assert main(["report", str(s), "--out", str(tmp_path / "p.html")]) == 2
    assert "exists and is not a gyrocompass report" in capsys.readouterr().err


def test_a_directory_that_holds_no_session_is_said_so_first(tmp_path, capsys):
    """``report DIR --out DIR/r.html`` of a directory without a session said that a report is never
    written into "the session directory it reads", of a directory that is no session."""
    notes = tmp_path / "notes"
    notes.mkdir()
    assert main(["report", str(notes), "--out", str(notes / "r.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert "manifest.jsonl is missing" in err and "session directory it reads" not in err, err
    assert len(err.splitlines()) == 1 and not (notes / "r.html").exists()


def test_a_level_stage_is_given_no_direction_and_fig_7_shows_the_whole_run(tmp_path, capsys, saved_figures):
    """A tilt inside its 2-sigma was given a direction; fig. 7's axis was cut at +-6 deg, which hid
    the first hours' errors and bounds."""
    res, _items, rows, _text = _seek_and_report(tmp_path, capsys, "2h")
    tilt = res["tilt"]
    text = rows["rotation axis tilt (accelerometer, 2-sigma)"][0]
    assert tilt["tilt_deg"] <= tilt["tilt_two_sigma_deg"]  # the default simulated stage is level
    assert "level within its uncertainty" in text and "toward" not in text
    fig7 = next(f for f in saved_figures if f["axes"][0]["title"] == "Heading estimate (fig. 7)")
    ax = fig7["axes"][0]
    assert ax["yscale"] == "symlog"
    import numpy as np

    err = ax["lines"]["estimation error"][1]
    assert np.nanmax(np.abs(err)) > 0  # every point of the run is drawn, the first hours too


def test_the_raw_rate_panel_keeps_every_samples_extremes(tmp_path, capsys):
    # the panel drew every k-th sample before: on a quantised gyro only the quantisation steps,
    # and a spike between the picks was lost; now each column holds its least and largest
    # sample. The reference is the segments read with pyarrow, apart from the package's reader.
    import numpy as np
    import pyarrow.parquet as pq

    from gyrocompass.analysis.report import _raw_rate
    from gyrocompass.core.records.samples import CHANNEL_RATE, PHASE_DWELL
    from gyrocompass.sessions.reader import open_session

    d = tmp_path / "s"
    assert main(["--quiet", "run", "seek", "--rate", "200", "--duration", "2h", "--dwell", "3min", "--seed", "4",
                 "--session", str(d)]) == 0
    capsys.readouterr()
    rates = []
    for seg in sorted((d / "segments").glob("*.parquet")):
        t = pq.read_table(seg, columns=["rate_deg_s", "phase", "channel", "flags"]).to_pydict()
        rates += [r for r, ph, ch, fl in zip(t["rate_deg_s"], t["phase"], t["channel"], t["flags"])
                  if ph == PHASE_DWELL and ch == CHANNEL_RATE and fl == 0]
    rates = np.array(rates)
    t, lo, hi, mean, *_ = _raw_rate(open_session(d))
    assert t.size <= 800 and np.all(np.diff(t) > 0)
    assert lo.min() == rates.min() and hi.max() == rates.max()  # the extremes of every sample survive
    assert np.all(lo <= mean) and np.all(mean <= hi)
    assert rates.size > 100 * t.size  # and they stand for far more samples than they are
