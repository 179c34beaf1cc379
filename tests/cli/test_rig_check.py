"""``gyrocompass rig check``: on a simulated rig and on the emulated lab through the real drivers,
the tilt it measures is the one the rig was given, and what is wrong is said."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from gyrocompass.cli.main import main
from gyrocompass.devices.emulators.lab import EmulatedLab


def _check_lab(rig, *extra):
    """``rig check RIG --seconds 1`` in a process of its own: (the completed process, its JSON or None)."""
    r = subprocess.run([sys.executable, "-m", "gyrocompass", "rig", "check", str(rig), "--seconds", "1", *extra],
                       capture_output=True, text=True, timeout=120)
    return r, (json.loads(r.stdout) if "--json" in extra else None)


def _check(args, capsys):
    code = main(["rig", "check", *args, "--json"])
    out = capsys.readouterr()
    return code, json.loads(out.out), out.err


def test_simulated_rig_tilt_is_found_and_called_out(tmp_path, capsys):
    rig = tmp_path / "tilted.toml"
    rig.write_text('[rig]\nkind = "sim"\n[truth]\nstage_tilt_deg = 0.3\nstage_tilt_azimuth_deg = 40\nheading_of_zero_deg = 10\n')
    code, found, err = _check([str(rig)], capsys)
    lv = found["level"]
    # the axis leans toward heading 40, i.e. stage angle 30 from a zero pointing at 10
    assert lv["tilt_deg"] == pytest.approx(0.3, abs=3 * lv["tilt_sd_deg"] + 0.005)
    assert lv["toward_stage_deg"] == pytest.approx(30.0, abs=2.0)
    assert code == 2 and any("level the stage" in p for p in found["problems"])
    # the failure is said like every other error: one line on stderr naming the problems
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gyrocompass: error: rig check found 1 problem(s): level:")
    assert found["stage_move"]["ok"] and found["gyro"]["samples"] == 5000


def test_a_level_simulated_rig_passes(tmp_path, capsys):
    rig = tmp_path / "level.toml"
    rig.write_text('[rig]\nkind = "sim"\n[truth]\nstage_tilt_deg = 0.02\n')
    code, found, err = _check([str(rig)], capsys)
    assert code == 0 and found["problems"] == [] and found["level"]["ok"]


@pytest.mark.slow  # real-time: waits on the emulated devices or a timeout
def test_emulated_lab_through_the_real_drivers(tmp_path):
    with EmulatedLab(heading_of_zero_deg=137.0, stage_tilt_deg=0.3, stage_tilt_azimuth_deg=50.0) as lab:
        rig = tmp_path / "lab.toml"
        rig.write_text(lab.rig_toml())
        r, found = _check_lab(rig, "--json")
        assert found["stage_device"]["kind"] == "vxm" and found["gyro_device"]["path"] == "bridge"
        assert found["gyro"]["rate_hz"] == pytest.approx(1000.0, rel=0.02)
        assert found["gyro"]["noise_rms_deg_s"] == pytest.approx(0.03, rel=0.1)  # the lab's white noise
        lv = found["level"]
        assert lv["tilt_deg"] == pytest.approx(0.3, abs=0.02) and lv["toward_stage_deg"] == pytest.approx(273.0, abs=3.0)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "rig check found" in r.stderr
        assert found["accel_axes"]["along_sensing_axis"] == "+x" and found["accel_axes"]["up"] == "+z"
        r, _ = _check_lab(rig)
        assert "accelerometer axes (rig file): part +x along the sensing axis, +y to its left, +z up" in r.stdout
        assert "accelerometer check: raise the end of the plate the gyro's sensing axis points to" in r.stdout
        # a controller that stops answering: the gyro is still checked, the problem named
        lab.vxm.fault = "silent"
        r, _ = _check_lab(rig)
        assert r.returncode == 2 and "problem: stage: VXM on" in r.stdout and "no answer to V" in r.stdout
        assert "samples at" in r.stdout


@pytest.mark.slow  # real-time: waits on the emulated devices
def test_a_part_mounted_turned_is_read_through_its_rig_files_mapping(tmp_path):
    """The lab's part lies with its -y along the sensing axis; its rig file says so, and the tilt
    comes out as for a part mounted straight.  A rig file that keeps the default mapping for that
    part reads the tilt a quarter turn off: the mapping is what turns the readings."""
    with EmulatedLab(heading_of_zero_deg=137.0, stage_tilt_deg=0.3, stage_tilt_azimuth_deg=50.0,
                     accel_along="-y", accel_up="+z") as lab:
        rig = tmp_path / "lab.toml"
        rig.write_text(lab.rig_toml())
        _r, found = _check_lab(rig, "--json")
        assert found["accel_axes"]["along_sensing_axis"] == "-y" and found["accel_axes"]["left"] == "+x"
        lv = found["level"]
        assert lv["tilt_deg"] == pytest.approx(0.3, abs=0.02) and lv["toward_stage_deg"] == pytest.approx(273.0, abs=3.0)
        wrong = tmp_path / "wrong.toml"
        wrong.write_text(lab.rig_toml().replace('accel_along = "-y"', 'accel_along = "+x"'))
        lv = _check_lab(wrong, "--json")[1]["level"]
        assert ((lv["toward_stage_deg"] - 273.0 + 180.0) % 360.0 - 180.0) == pytest.approx(90.0, abs=5.0)


def test_rig_check_sim_checks_the_default_simulated_rig(capsys):
    code, found, err = _check(["sim", "--seconds", "1"], capsys)
    assert found["kind"] == "sim" and found["gyro"]["samples"] == 1000 and "level" in found
    assert found["accel_axes"]["source"] == "simulator"
