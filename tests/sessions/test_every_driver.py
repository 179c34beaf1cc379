"""The whole life of a session on every driver combination (issue 20): the simulated rig, and the
VXM and Zaber stages each with the bridge, the host-polled SCC1300 (spidev, its part emulated in
the sampling process) and a serial-lines gyro, all on emulators through the real drivers.  Each
run is killed (SIGKILL) once two steps are in the session, resumed to its end (the stage homed
and returned), replayed to the resumed result, and reported.  A serial-lines session could not be
replayed, resumed or reported at all before (its rig header failed its own check)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gyrocompass.cli.main import main
from gyrocompass.devices.emulators.bridge import BridgeEmulator
from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator
from gyrocompass.devices.emulators.serial_lines import LineGyroEmulator
from gyrocompass.devices.emulators.vxm import VXMEmulator
from gyrocompass.devices.emulators.zaber import ZaberEmulator

# spidev's module surface for the sampling process: /dev/spidev0.0 is the emulated part's gyro,
# /dev/spidev0.1 its accelerometer (the part lives in the process that opens it)
FAKE_SPIDEV = '''
import random
from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator

_rng = random.Random(7)
_PART = SCC1300Emulator(rate_deg_s=lambda t: 0.1 + 0.05 * _rng.gauss(0.0, 1.0), powered_at_s=0.0, startup_s=0.0)


class SpiDev:
    def open(self, bus, dev):
        self.dev = dev

    def xfer2(self, values):
        data = bytes(values)
        return list(_PART.exchange(data) if self.dev == 0 else _PART.exchange_accel(data))

    def close(self):
        pass
'''

SENSOR = """name = "quiet-test"
description = "the emulated parts' gyro, as the estimators are told"
sources = ["tests/sessions/test_every_driver.py"]
arw_deg_rth = 0.1
bias_instability_deg_h = 0.05
sample_rate_hz = 1000.0
quantization_deg_s = 0.02
range_deg_s = 100.0
"""

STAGES = ("vxm", "zaber")
GYROS = ("bridge", "polled", "serial-lines")
CASES = [("sim", "sim")] + [(s, g) for s in STAGES for g in GYROS]


def _stage(kind, stack):
    if kind == "vxm":
        emu = stack.enter(VXMEmulator(time_scale=20.0, home_switch_steps=0))
        return emu, f'[stage]\ndriver = "vxm"\nport = "{emu.port}"\n'
    emu = stack.enter(ZaberEmulator(time_scale=20.0))
    return emu, f'[stage]\ndriver = "zaber"\nport = "{emu.port}"\n'


def _gyro(kind, stack):
    if kind == "bridge":
        part = SCC1300Emulator(rate_deg_s=lambda t: 0.1, powered_at_s=0.0, startup_s=0.0)
        emu = stack.enter(BridgeEmulator(part, rate_hz=1000.0))
        return f'[gyro]\ndriver = "scc1300"\ntransport = "bridge"\nport = "{emu.port}"\nrate_hz = 1000.0\n'
    if kind == "polled":
        return ('[gyro]\ndriver = "scc1300"\ntransport = "spidev"\ndevice = "/dev/spidev0.0"\n'
                'accel_device = "/dev/spidev0.1"\nrate_hz = 500.0\n')
    emu = stack.enter(LineGyroEmulator(lambda t: 0.1, rate_hz=100.0))
    return (f'[gyro]\ndriver = "serial-lines"\nport = "{emu.port}"\nrate_hz = 100.0\n'
            'columns = ["t_s", "rate_deg_s", "temperature_c"]\n')


class _Stack:
    def __init__(self):
        self.items = []

    def enter(self, cm):
        self.items.append(cm)
        return cm

    def close(self):
        for cm in reversed(self.items):
            cm.close()


def _steps(session: Path) -> int:
    try:
        lines = (session / "manifest.jsonl").read_text().splitlines()
    except OSError:
        return 0
    n = 0
    for line in lines:
        try:
            n += json.loads(line).get("type") == "step"
        except json.JSONDecodeError:
            pass
    return n


def _gyrocompass(args, env, timeout=180):
    return subprocess.run([sys.executable, "-m", "gyrocompass", "--quiet", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.mark.slow  # real time: emulated devices, a kill and a resume per case
@pytest.mark.parametrize("stage,gyro", CASES, ids=[f"{s}-{g}" for s, g in CASES])
def test_run_kill_resume_replay_report(tmp_path, capsys, stage, gyro):
    (tmp_path / "quiet.toml").write_text(SENSOR)
    fake = tmp_path / "fake_modules"
    fake.mkdir()
    (fake / "spidev.py").write_text(FAKE_SPIDEV)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(fake), *filter(None, [os.environ.get("PYTHONPATH")])])}
    stack = _Stack()
    try:
        if stage == "sim":
            rig_text = '[rig]\nkind = "sim"\n'
            extra = ["--seed", "4", "--true-heading", "30", "--rate", "20"]
        else:
            _emu, stage_text = _stage(stage, stack)
            rig_text = (f'[rig]\nkind = "hardware"\nlatitude_deg = 61.449\nsensor = "{tmp_path / "quiet.toml"}"\n\n'
                        + stage_text + "\n" + _gyro(gyro, stack))
            extra = []
        rig = tmp_path / "rig.toml"
        rig.write_text(rig_text)
        # a kill that lands after the run has recorded its end (the loop below starved of CPU on a
        # loaded machine, the run not) resumes nothing: then once more, with a run four times longer
        for attempt, duration in enumerate(("7s", "28s") if stage != "sim" else ("2h", "8h")):
            session = tmp_path / f"s{attempt}"
            run = [sys.executable, "-m", "gyrocompass", "--quiet", "run", "seek", "--rig", str(rig), "--dwell", "0.6s",
                   "--settle", "0.1s", "--duration", duration, "--session", str(session), *extra]
            if stage == "sim":
                run[run.index("0.6s")] = "5min"
            proc = subprocess.Popen(run, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
            deadline = time.monotonic() + 120
            while _steps(session) < 2 and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            if proc.poll() is None:
                proc.send_signal(signal.SIGKILL)
            out, err = proc.communicate(timeout=30)
            if stage != "sim":  # a simulated run may finish before the kill lands; a real-time one may not
                assert proc.returncode == -signal.SIGKILL, (proc.returncode, err)
            assert _steps(session) >= 2, err
            r = _gyrocompass(["resume", str(session), "--json"], env)
            assert r.returncode == 0, r.stderr
            resumed = json.loads(r.stdout.strip().splitlines()[-1])
            # a session's time runs on while it is down: where the resume got going only after the
            # 7-s budget (a loaded machine; seen: 8.1 s after the start, one pair), it completes at
            # once, having measured nothing new; then too once more, four times longer
            if resumed["status"] == "completed" and resumed["pairs"] >= 2:
                break
        assert resumed["status"] == "completed" and resumed["pairs"] >= 2
        # the readers in this process (the run and the resume above are the processes that matter:
        # killed, and started afresh)
        assert main(["--quiet", "replay", str(session), "--json"]) == 0
        replayed = json.loads(capsys.readouterr().out)
        assert replayed["pairs"] == resumed["pairs"]
        assert replayed["heading_deg"] == pytest.approx(resumed["heading_deg"], abs=1e-9)
        report = tmp_path / "report.html"
        assert main(["--quiet", "report", str(session), "--out", str(report)]) == 0, capsys.readouterr().err
        assert report.stat().st_size > 10_000 and "seek" in report.read_text()
    finally:
        stack.close()
