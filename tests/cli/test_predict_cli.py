import json

import numpy as np
import pytest

from gyrocompass.cli.main import main


def test_predict_json_for_the_papers_setup(capsys):
    assert main(["predict", "--sensor", "scc1300-d02", "--latitude", "61.449", "--protocol", "seek",
                 "--dwell", "5min", "--dead-time", "20s", "--duration", "8h", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("times_s", "heading_two_sigma_deg", "cramer_rao_two_sigma_deg", "time_to_two_sigma_s", "optimal_dwell_s", "sources"):
        assert key in doc
    assert set(doc["time_to_two_sigma_s"]) == {"5", "2", "1"}
    assert len(doc["times_s"]) == len(doc["heading_two_sigma_deg"]) == len(doc["cramer_rao_two_sigma_deg"])
    assert 3.0 < doc["heading_two_sigma_deg"][-1] < 5.5


def test_four_position_adds_earth_rate(capsys, tmp_path):
    png = tmp_path / "p.png"
    assert main(["predict", "--latitude", "61.449", "--protocol", "earth-rate", "--duration", "16h", "--json",
                 "--plot", str(png)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["earth_rate_two_sigma_deg_s"]) == len(doc["times_s"])
    assert png.stat().st_size > 5000


def test_from_a_recording_to_a_prediction_in_two_commands(tmp_path, capsys):
    rec = tmp_path / "g.csv"
    rng = np.random.default_rng(0)
    y = 0.01 * rng.normal(size=100_000) + np.cumsum(rng.normal(size=100_000)) * 2e-6
    with open(rec, "w") as fh:
        fh.write("time_s,rate_deg_s\n")
        fh.writelines(f"{i / 10:.1f},{v:.7f}\n" for i, v in enumerate(y))
    assert main(["allan", str(rec), "--json"]) == 0
    allan_json = tmp_path / "a.json"
    allan_json.write_text(capsys.readouterr().out)
    assert main(["predict", "--allan", str(allan_json), "--latitude", "45", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert "from" in doc["sensor"] and doc["heading_two_sigma_deg"][-1] > 0


@pytest.mark.parametrize(
    "args,match",
    [
        (["--latitude", "90"], "pole"),
        (["--latitude", "45", "--dwell", "0s"], "must be > 0"),
        (["--latitude", "45", "--dwell", "-1min"], "must be > 0"),
        (["--latitude", "45", "--duration", "2min"], "shorter than one reversal pair"),
        (["--latitude", "45", "--allan", "/nonexistent.json"], "no such file"),
    ],
)
def test_bad_predict_arguments(capsys, args, match):
    assert main(["predict", *args]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1


def test_polar_latitude_warns_in_one_line(capsys):
    assert main(["predict", "--latitude", "85", "--json"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [l for l in err if l.startswith("gyrocompass: warning:")] and "8.7 %" in err[0]
