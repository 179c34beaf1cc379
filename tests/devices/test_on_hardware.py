"""On the real rig, opt-in: ``pytest --hardware lab.toml tests/devices/test_on_hardware.py``.

Skipped without ``--hardware``.  The same checks as the emulator tests, on the devices the rig
file names: the stage moves and reads back, the gyro streams at its rate, a short seek records a
session that replay reads.  (Run them against ``gyrocompass emulate --rig-out lab.toml`` to see
them pass without hardware.)
"""

from __future__ import annotations

import json

import pytest

from gyrocompass.cli.main import main

pytestmark = pytest.mark.hardware


@pytest.fixture
def rig_file(request):
    return request.config.getoption("--hardware")


def test_stage_moves_and_reads_back(rig_file, capsys):
    assert main(["stage", rig_file, "position"]) == 0
    start = float(capsys.readouterr().out)
    assert main(["stage", rig_file, "turn", "10"]) == 0
    assert float(capsys.readouterr().out) == pytest.approx(start + 10.0, abs=0.011)
    assert main(["stage", rig_file, "move", f"{start}"]) == 0
    assert float(capsys.readouterr().out) == pytest.approx(start, abs=0.011)


def test_rig_check_reports_the_gyro_at_its_rate(rig_file, capsys):
    main(["rig", "check", rig_file, "--seconds", "3", "--json"])
    found = json.loads(capsys.readouterr().out)
    gyro = found["gyro"]
    assert gyro["rate_hz"] == pytest.approx(gyro["nominal_rate_hz"], rel=0.05)
    assert not any(p.startswith(("stage:", "gyro:")) for p in found["problems"]), found["problems"]


def test_a_short_seek_records_a_session(rig_file, tmp_path, capsys):
    session = str(tmp_path / "s")
    assert main(["run", "seek", "--rig", rig_file, "--dwell", "5s", "--settle", "1s", "--duration", "2min",
                 "--session", session, "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["pairs"] >= 2
    assert main(["replay", session, "--json"]) == 0
