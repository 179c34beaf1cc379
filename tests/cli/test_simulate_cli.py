import json

import pyarrow.parquet as pq
import pytest

from gyrocompass.cli.main import main


def test_simulate_then_allan_shows_the_papers_figures(tmp_path, capsys):
    out = tmp_path / "scc.parquet"
    assert main(["simulate", "--sensor", "scc1300-d02", "--latitude", "61.449", "--heading", "90",
                 "--duration", "2h", "--seed", "1", "--out", str(out)]) == 0
    meta = json.loads(pq.ParquetFile(out).schema_arrow.metadata[b"gyrocompass"])
    assert meta["seed"] == 1 and meta["truth"]["heading_of_zero_deg"] == 90.0 and meta["sensor"]["name"] == "scc1300-d02"
    cols = pq.ParquetFile(out).schema_arrow.names
    assert cols == ["time_s", "rate_deg_s", "temperature_c", "stage_angle_deg"]
    capsys.readouterr()
    assert main(["allan", str(out), "--taus", "0.001,1000", "--json"]) == 0
    (doc,) = json.loads(capsys.readouterr().out)
    assert doc["rate_hz"] == pytest.approx(1000.0)
    rms = doc["oadev"][0]  # at one sample the deviation is the sample-to-sample scatter
    assert 0.02 < rms < 0.06
    assert doc["oadev"][1] == pytest.approx(3.4e-4, rel=0.15)  # paper, section 3.1
    t = pq.read_table(out, columns=["rate_deg_s"])["rate_deg_s"].to_numpy()
    assert t.std() == pytest.approx(0.06, rel=0.1)  # table 2: RMS noise 0.06 deg/s
    # 2 h do not reach this gyro's floor: the verdict is inconclusive, with the record that would
    # decide, and the bias instability is shown as the upper bound it is
    assert main(["allan", str(out), "--latitude", "61.449"]) == 0
    text = capsys.readouterr().out
    assert "INCONCLUSIVE" in text and "would decide" in text and "CAN gyrocompass" not in text
    bi_line = next(line for line in text.splitlines() if line.strip().startswith("bias instability (deg/h)"))
    assert "(upper bound)" in bi_line


@pytest.mark.parametrize(
    "args,match",
    [
        (["--duration", "-5min"], "must be > 0"),
        (["--duration", "soon"], "not a duration"),
        (["--sensor", "nope"], "neither a preset"),
        (["--latitude", "91"], "outside [-90, 90]"),
        (["--rate", "0"], "must be > 0"),
        (["--duration", "8000h", "--rate", "10000"], "2.88e+11 samples need up to 3.46e+03 GB"),  # before a byte is written
        (["--duration", "1000000h"], "longer than a year"),
        (["--out", "/nonexistent-dir/x.parquet"], "does not exist"),
    ],
)
def test_bad_parameters_exit_2(tmp_path, capsys, args, match):
    base = {"--sensor": "scc1300-d02", "--latitude": "45", "--duration": "10s", "--out": str(tmp_path / "x.parquet")}
    for k, v in zip(args[::2], args[1::2]):
        base[k] = v
    argv = ["simulate"] + [a for kv in base.items() for a in kv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.parquet").exists()


def test_sensors_list_and_show(capsys):
    assert main(["sensors", "list"]) == 0
    assert "scc1300-d02" in capsys.readouterr().out
    assert main(["sensors", "show", "hg1700"]) == 0
    assert "Honeywell" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["simulate", "run"])
def test_one_rate_rule_for_simulate_and_run(tmp_path, capsys, command):
    # below twice the sensor's 11.5 Hz bandwidth, both lower it to the new Nyquist frequency and say so
    if command == "simulate":
        argv = ["simulate", "--sensor", "scc1300-d02", "--latitude", "45", "--duration", "60s", "--rate", "20",
                "--out", str(tmp_path / "x.parquet")]
    else:
        argv = ["run", "seek", "--rate", "20", "--duration", "10min", "--dwell", "2min", "--session", str(tmp_path / "s")]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "--rate 20 Hz is below twice scc1300-d02's 11.5 Hz bandwidth: its bandwidth is lowered to 10 Hz" in err
    if command == "simulate":
        meta = json.loads(pq.ParquetFile(tmp_path / "x.parquet").schema_arrow.metadata[b"gyrocompass"])
        assert meta["sensor"]["bandwidth_hz"] == 10.0
