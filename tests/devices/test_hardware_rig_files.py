"""Hardware rig files: every mistake is one line naming the file, the table and the key, exit 2,
before any device is touched; and the flags that only a simulation takes are refused."""

from __future__ import annotations

import pytest

from gyrocompass.cli.main import main

GOOD_STAGE = '[stage]\ndriver = "vxm"\nport = "/dev/ttyUSB0"\n'
GOOD_GYRO = '[gyro]\ndriver = "scc1300"\ntransport = "bridge"\nport = "/dev/ttyACM0"\n'
HEAD = '[rig]\nkind = "hardware"\nlatitude_deg = 61.449\n'

CASES = [
    (HEAD + GOOD_STAGE.replace("port", "prot") + GOOD_GYRO, "[stage]: unknown key 'prot' (did you mean 'port'?)"),
    (HEAD + GOOD_STAGE.replace('"vxm"', '"velmex"') + GOOD_GYRO, "[stage]: driver='velmex' is unknown; drivers: vxm, zaber"),
    (HEAD + '[stage]\ndriver = "vxm"\n' + GOOD_GYRO, "[stage]: port is missing"),
    (HEAD + GOOD_STAGE + 'direction = "up"\n' + GOOD_GYRO, "direction='up' must be 'cw' or 'ccw'"),
    (HEAD + GOOD_STAGE + "baud = 9600.5\n" + GOOD_GYRO, "baud"),
    (HEAD + GOOD_STAGE + "steps_per_deg = -100\n" + GOOD_GYRO, "steps_per_deg=-100 must be a number > 0"),
    (HEAD + GOOD_STAGE + GOOD_GYRO.replace('"bridge"', '"i2c"'), "transport='i2c' must be one of bridge, spidev, ftdi"),
    (HEAD + GOOD_STAGE + '[gyro]\ndriver = "scc1300"\ntransport = "spidev"\n', "transport 'spidev' needs device"),
    (HEAD + GOOD_STAGE + GOOD_GYRO + "rate_hz = 0\n", "rate_hz=0 must be a number > 0"),
    (HEAD + GOOD_STAGE + GOOD_GYRO + 'columns = ["rate_deg_s"]\n', "unknown key 'columns'"),
    ('[rig]\nkind = "hardware"\n' + GOOD_STAGE + GOOD_GYRO, "no latitude: give [rig] latitude_deg or --latitude"),
    ('[rig]\nkind = "hardware"\nlatitude_deg = 91\n' + GOOD_STAGE + GOOD_GYRO, "latitude_deg=91"),
    (HEAD, "needs a [stage] table, a [gyro] table, or both"),
    (HEAD + GOOD_STAGE + GOOD_GYRO + "[truth]\nstage_tilt_deg = 1\n", "unknown table [truth]"),
    (HEAD + 'sensor = "no-such-gyro"\n' + GOOD_STAGE + GOOD_GYRO, "no-such-gyro"),
    (HEAD + GOOD_STAGE + GOOD_GYRO + 'accel_along = "x"\n', "accel_along='x' must name one of the part's axes with its sign"),
    (HEAD + GOOD_STAGE + GOOD_GYRO + 'accel_along = "+z"\n', "accel_along='+z' and accel_up='+z' name one axis"),
    (HEAD + GOOD_STAGE + GOOD_GYRO + "accel_up = 3\n", "accel_up=3 must be"),
]


@pytest.mark.parametrize("text,expected", CASES)
def test_a_bad_hardware_rig_file_is_one_line(tmp_path, capsys, text, expected):
    rig = tmp_path / "rig.toml"
    rig.write_text(text)
    code = main(["run", "seek", "--rig", str(rig), "--session", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and err.startswith("gyrocompass: error:"), err
    assert expected in err, err
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("flag", [["--seed", "3"], ["--true-heading", "10"], ["--rate", "20"], ["--initial-offset", "5"]])
def test_simulation_flags_are_refused_on_hardware(tmp_path, capsys, flag):
    rig = tmp_path / "rig.toml"
    rig.write_text(HEAD + GOOD_STAGE + GOOD_GYRO)
    code = main(["run", "seek", "--rig", str(rig), *flag, "--session", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2 and "applies to a simulated rig only" in err


def test_earth_rate_on_hardware_needs_the_known_heading(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text(HEAD + GOOD_STAGE + GOOD_GYRO)
    assert main(["run", "earth-rate", "--rig", str(rig), "--session", str(tmp_path / "s")]) == 2
    assert "needs --known-heading" in capsys.readouterr().err


def test_a_port_that_is_not_there(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text(HEAD + GOOD_STAGE.replace("/dev/ttyUSB0", "/dev/ttyUSB97") + GOOD_GYRO)
    assert main(["run", "seek", "--rig", str(rig), "--session", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "VXM on /dev/ttyUSB97: cannot open the port" in err and err.count("\n") == 1


def test_the_stage_command_wants_a_hardware_rig(tmp_path, capsys):
    rig = tmp_path / "sim.toml"
    rig.write_text('[rig]\nkind = "sim"\n')
    assert main(["stage", str(rig), "position"]) == 2
    assert "drives real hardware" in capsys.readouterr().err
    rig.write_text(HEAD + GOOD_GYRO)
    assert main(["stage", str(rig), "position"]) == 2
    assert "no [stage] table" in capsys.readouterr().err
