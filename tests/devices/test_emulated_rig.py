"""The closed-loop seek end to end on the emulated lab: the VXM and the bridge on ptys, through the
real drivers, the hardware rig kind and the session runner, in real time with short dwells; then
replay and report read the session.  And the session keeps what it recorded when the stage goes
silent mid-run."""

from __future__ import annotations

import json
import math

import pytest

from gyrocompass.cli.main import main
from gyrocompass.devices.emulators.lab import EmulatedLab

# a quiet gyro (white noise 0.03 deg/s a sample at 1 kHz, which dithers the 0.02 deg/s step), and
# the sensor file that says so: ARW = 0.03 / sqrt(1000) deg/sqrt(s) = 0.0569 deg/sqrt(h)
QUIET = """name = "quiet-scc1300"
description = "the emulated lab's gyro"
sources = ["tests/devices/test_emulated_rig.py"]
arw_deg_rth = 0.0569
bias_instability_deg_h = 0.05
rrw_deg_h_rth = 0.01
bandwidth_hz = 500.0
sample_rate_hz = 1000.0
quantization_deg_s = 0.02
range_deg_s = 100.0
temp_coeff_deg_s_per_c = 0.0
temp_ref_c = 25.0
turn_on_bias_sd_deg_s = 0.2
scale_factor_error_ppm = 0.0
scale_factor_asymmetry_ppm = 0.0
cross_axis_sensitivity = 0.0
temperature_rate_hz = 2.0
temperature_noise_c = 0.1
temperature_resolution_c = 0.0
"""


@pytest.fixture
def lab(tmp_path):
    (tmp_path / "quiet.toml").write_text(QUIET)
    # the table's axis leans 0.3 deg toward heading 50: the bridge streams the part's accelerometer
    with EmulatedLab(heading_of_zero_deg=137.0, seed=5, stage_tilt_deg=0.3, stage_tilt_azimuth_deg=50.0) as lab:
        (tmp_path / "lab.toml").write_text(lab.rig_toml(sensor=str(tmp_path / "quiet.toml")))
        yield lab


@pytest.mark.slow  # real-time: waits on the emulated devices or a timeout
def test_seek_end_to_end_on_the_emulated_lab(lab, tmp_path, capsys):
    rig, session = str(tmp_path / "lab.toml"), str(tmp_path / "s")
    code = main(["run", "seek", "--rig", rig, "--dwell", "2s", "--settle", "0.3s", "--duration", "40s",
                 "--session", session, "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    res = json.loads(out.out.strip().splitlines()[-1])
    assert res["status"] == "completed" and res["pairs"] >= 3 and res["estimator"] == "best"
    assert "heading_deg" in res and res["heading_two_sigma_deg"] > 0
    # the same kind of result as the simulated rig, and right: the error from the lab's truth
    err = (res["heading_deg"] - 137.0 + 180.0) % 360.0 - 180.0
    assert abs(err) < 1.5 * res["heading_two_sigma_deg"], (err, res["heading_two_sigma_deg"])
    # every dwell kept the accelerometer's means, from which the session fitted the tilt (toward
    # stage angle 50 - 137 = -87 deg), and compensated it
    tilt = res["tilt"]
    assert tilt["compensated"] and tilt["n_dwells"] == 2 * res["pairs"]
    assert tilt["tilt_deg"] == pytest.approx(0.3, abs=0.02)
    assert (tilt["toward_stage_deg"] - 273.0 + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=5.0)
    # replay recomputes it from the recorded samples; the report reads it, with the acquisition figures
    assert main(["replay", session, "--json"]) == 0
    replayed = json.loads(capsys.readouterr().out)
    assert math.isclose(replayed["heading_deg"], res["heading_deg"], abs_tol=1e-9)
    assert main(["report", session, "--out", str(tmp_path / "r.html")]) == 0
    capsys.readouterr()
    summary = json.loads((tmp_path / "r.json").read_text())
    acq = summary["acquisition"]
    assert acq["nominal_rate_hz"] == 1000.0 and acq["achieved_rate_hz"] == pytest.approx(1000.0, rel=0.02)
    assert acq["samples"] >= 0.95 * 1000 * res["elapsed_s"] and acq.get("dropped_frames", 0) == 0
    assert summary["rig"]["stage"]["kind"] == "vxm" and summary["rig"]["gyro"]["path"] == "bridge"
    # every move was commanded and read back through the VXM
    assert lab.vxm.programs_run >= 2 * res["pairs"]


def test_a_stage_that_goes_silent_mid_run_keeps_the_session(lab, tmp_path, capsys):
    import threading

    rig, session = str(tmp_path / "lab.toml"), str(tmp_path / "s")
    timer = threading.Timer(5.0, lambda: setattr(lab.vxm, "silent_after_run", True))
    timer.start()
    code = main(["run", "seek", "--rig", rig, "--dwell", "1s", "--settle", "0.2s", "--duration", "60s",
                 "--session", session, "--json"])
    timer.cancel()
    err = capsys.readouterr().err
    assert code == 2
    lines = [x for x in err.splitlines() if x.startswith("gyrocompass: error:")]
    assert len(lines) == 1 and "VXM on" in lines[0] and "no answer" in lines[0], err
    # what was recorded is intact: replay reads it
    assert main(["replay", session, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["pairs"] >= 1


@pytest.mark.slow  # real-time: waits on the emulated devices or a timeout
def test_resume_rehomes_and_returns_the_stage(lab, tmp_path, capsys):
    import signal
    import subprocess
    import sys
    import time

    rig, session = str(tmp_path / "lab.toml"), str(tmp_path / "s")
    proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", "run", "seek", "--rig", rig, "--dwell", "1s",
                             "--settle", "0.2s", "--duration", "35s", "--session", session],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # signalled once its run has steps in the session (a fixed sleep under load could land while
    # the process was still importing, before any handler stood: exit -15, not 143)
    manifest = tmp_path / "s" / "manifest.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if manifest.exists() and manifest.read_text().count('"type": "step"') + manifest.read_text().count('"type":"step"') >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM, err
    before = len(lab.vxm.received)
    lab.vxm.position += 777.0  # someone turned the table by hand while the program was down: the count keeps
    assert main(["resume", session, "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["status"] == "completed" and res["pairs"] >= 2
    # the resume homed the table (to the negative limit switch) before it went on
    assert b"I1M-0" in bytes(lab.vxm.received[before:])
    # and the zero means what it meant: the heading of the stage zero is still the lab's 137 deg
    err = (res["heading_deg"] - 137.0 + 180.0) % 360.0 - 180.0
    assert abs(err) < 1.5 * res["heading_two_sigma_deg"] + 1e-9, (err, res["heading_two_sigma_deg"])
    assert main(["replay", session, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["pairs"] == res["pairs"]


@pytest.mark.slow  # real-time: waits on the emulated devices
def test_earth_rate_characterize_and_sweep_end_to_end_on_the_emulated_lab(lab, tmp_path, capsys):
    # the other protocols through the same drivers: N, E, S, W dwells turned back and forth by
    # the VXM, a static recording, and a short sweep (fig. 6 with four positions), each
    # recorded, then replayed from its samples
    rig = str(tmp_path / "lab.toml")
    for protocol, extra in (("earth-rate", ["--dwell", "1s", "--settle", "0.2s", "--duration", "11s"]),
                            ("characterize", ["--duration", "5s"]),
                            ("sweep", ["--dwell", "1.5s", "--settle", "0.2s", "--step", "90", "--span", "270",
                                       "--duration", "60s"])):
        session = str(tmp_path / protocol)
        known = [] if protocol == "sweep" else ["--known-heading", "137"]
        code = main(["run", protocol, "--rig", rig, *known, *extra, "--session", session, "--json"])
        out = capsys.readouterr()
        assert code == 0, out.err
        res = json.loads(out.out.strip().splitlines()[-1])
        assert res["status"] == "completed"
        assert main(["replay", session, "--json"]) == 0
        replayed = json.loads(capsys.readouterr().out)
        if protocol == "sweep":
            # four positions a quarter turn apart, each a pair: the sine fit finds the lab's zero.
            # Its own 2-sigma comes from the residuals of four pairs with two unknowns, two degrees
            # of freedom, and is as wide as those residuals happen to be (once 5.3 deg, when
            # twice the residual sigma was reported, for an error of 9.8).  The bound is the lab's
            # own noise instead: a pair's difference of two 1.5-s means of 0.03-deg/s samples with
            # the 0.02-deg/s step (uniform, q^2/12), against twice the horizontal Earth rate, at
            # four positions whose sines' squares sum to 2
            assert res["pairs"] == 4 and replayed["heading_deg"] == pytest.approx(res["heading_deg"], abs=1e-9)
            err = (res["heading_deg"] - 137.0 + 180.0) % 360.0 - 180.0
            per_dwell = 1.5 * lab.bridge.rate_hz  # the --dwell above
            pair_sd = math.sqrt(2.0 * (lab.noise_deg_s**2 + 0.02**2 / 12.0) / per_dwell)
            horizontal = 360.0 / 86164.0905 * math.cos(math.radians(lab.latitude_deg))
            sd_deg = math.degrees(pair_sd / (2.0 * horizontal * math.sqrt(2.0)))  # 11.3 deg
            assert abs(err) < 4.0 * sd_deg, (err, sd_deg, res["heading_two_sigma_deg"])
            assert res["tilt"]["tilt_deg"] == pytest.approx(0.3, abs=0.02)
        elif protocol == "earth-rate":
            assert res["dwells"] >= 6
            # the lab's Earth rate at its latitude, within 3 sigma of a few quiet 1-s dwells
            assert abs(res["earth_rate_deg_s"] - res["theoretical_earth_rate_deg_s"]) < 1.5 * res["earth_rate_two_sigma_deg_s"]
            assert replayed["earth_rate_deg_s"] == pytest.approx(res["earth_rate_deg_s"], abs=1e-12)
        else:
            assert res["n_samples"] >= 0.95 * 1000 * 5
            # the quiet gyro's white noise: ARW 0.0569 deg/sqrt(h), from 5 s of real-time samples
            arw = res["allan"]["noise"]["arw_deg_rth"]
            assert arw == pytest.approx(0.0569, rel=0.25)
            assert replayed["n_samples"] == res["n_samples"]
