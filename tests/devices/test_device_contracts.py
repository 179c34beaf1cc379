"""Every stage and every gyro, simulated or real (on its emulator), keeps the same contract:
what the experiments rely on, checked once for all of them."""

from __future__ import annotations

import time

import numpy as np
import pytest

from gyrocompass.devices.emulators.bridge import BridgeEmulator
from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator
from gyrocompass.devices.emulators.scripted import ScriptedLink
from gyrocompass.devices.emulators.serial_lines import LineGyroEmulator
from gyrocompass.devices.emulators.vxm import VXMEmulator
from gyrocompass.devices.emulators.zaber import ZaberEmulator
from gyrocompass.devices.hardware.acquisition import HardwareClock, PolledGyro
from gyrocompass.devices.hardware.bridge import BridgeGyro
from gyrocompass.devices.hardware.scc1300 import SCC1300
from gyrocompass.devices.hardware.serial_lines import SerialLinesGyro
from gyrocompass.devices.hardware.spi import FunctionPort
from gyrocompass.devices.hardware.vxm import VXMStage
from gyrocompass.devices.hardware.zaber import ZaberStage
from gyrocompass.devices.interfaces import Clock, Gyro, Stage
from gyrocompass.devices.sim.sim_rig import make_sim_rig
from gyrocompass.devices.sim.world import Truth
from gyrocompass.io.sensor_files import load_sensor


def _sim():
    rig = make_sim_rig(load_sensor("scc1300-d02").with_changes(sample_rate_hz=100.0, bandwidth_hz=11.5),
                       Truth(61.449, 0.0), seed=1)
    return rig, rig.clock, rig.close


def sim_stage():
    rig, clock, close = _sim()
    return rig.stage, clock, close


def vxm_stage():
    emu = VXMEmulator(time_scale=50)
    st = VXMStage.open(emu.port)
    return st, HardwareClock(), lambda: (st.close(), emu.close())


def zaber_stage():
    emu = ZaberEmulator(time_scale=50)
    st = ZaberStage.open(emu.port)
    return st, HardwareClock(), lambda: (st.close(), emu.close())


@pytest.mark.parametrize("make", [sim_stage, vxm_stage, zaber_stage], ids=["sim", "vxm", "zaber"])
def test_stage_contract(make):
    stage, clock, close = make()
    try:
        assert isinstance(stage, Stage) and isinstance(clock, Clock)
        step = 0.01
        for target in (90.0, -45.5, 370.0, 0.0):
            stage.move_to(target)
            stage.wait_until_stopped(60.0)
            assert not stage.is_moving()
            assert abs(stage.angle_deg() - target) <= step / 2 + 1e-9
        stage.move_to(33.0)
        stage.wait_until_stopped(60.0)
        stage.home(60.0)
        assert stage.angle_deg() == 0.0
        stage.stop()  # at rest: harmless
        assert isinstance(stage.describe(), dict) and stage.describe()
    finally:
        close()
    stage.close()  # idempotent


def sim_gyro():
    rig, clock, close = _sim()
    return rig.gyro, clock, close


def bridge_gyro():
    emu = BridgeEmulator(SCC1300Emulator(lambda t: 0.1, powered_at_s=0.0, startup_s=0.0), rate_hz=500.0)
    clock = HardwareClock()
    g = BridgeGyro.open(emu.port, clock)
    return g, clock, lambda: (g.close(), emu.close())


def polled_gyro():
    emu = SCC1300Emulator(lambda t: 0.1, powered_at_s=0.0, startup_s=0.0)
    part = SCC1300(FunctionPort(emu.exchange))
    part.start(power_up_s=0.0)
    clock = HardwareClock()
    g = PolledGyro(part.read_rate, part.read_temperature, clock, rate_hz=500.0, range_deg_s=100.0,
                   describe=part.describe, close=part.close)
    return g, clock, g.close


def lines_gyro():
    emu = LineGyroEmulator(lambda t: 0.1, rate_hz=200.0)
    clock = HardwareClock()
    g = SerialLinesGyro.open(emu.port, clock, rate_hz=200.0, columns=("t_s", "rate_deg_s", "temperature_c"))
    return g, clock, lambda: (g.close(), emu.close())


@pytest.mark.parametrize("make", [sim_gyro, bridge_gyro, polled_gyro, lines_gyro], ids=["sim", "bridge", "polled", "lines"])
def test_gyro_contract(make):
    gyro, clock, close = make()
    try:
        assert isinstance(gyro, Gyro)
        blocks = []
        for _ in range(3):
            clock.sleep(0.4)
            blocks.append(gyro.read())
        t = np.concatenate([b.time_s for b in blocks])
        # each sample once, in time order, across reads, at about the nominal rate
        assert t.size > 0 and np.all(np.diff(t) > 0)
        span = t[-1] - t[0]
        assert t.size == pytest.approx(span * gyro.sample_rate_hz, rel=0.2, abs=5)
        for b in blocks:
            assert b.rate_deg_s.shape == b.time_s.shape == b.sample_flags().shape
            assert b.temp_time_s.shape == b.temperature_c.shape and np.all(np.isfinite(b.rate_deg_s))
            assert b.time_s.size == 0 or b.time_s[-1] <= clock.now_s() + 1e-6
        assert sum(b.temp_time_s.size for b in blocks) >= 1
        assert isinstance(gyro.describe(), dict) and gyro.describe()
    finally:
        close()
    gyro.close()  # idempotent


def test_serial_lines_without_time_and_with_line_noise():
    emu = LineGyroEmulator(lambda t: -0.2, rate_hz=200.0, with_time=False)
    emu.bad_every = 10
    g = SerialLinesGyro.open(emu.port, HardwareClock(), rate_hz=200.0, columns=("rate_deg_s", "temperature_c"))
    time.sleep(0.6)
    g.close()
    b = g.read()
    st = g.acquisition()
    assert np.allclose(b.rate_deg_s, -0.2) and b.n > 50
    assert st["malformed_lines"] == pytest.approx(b.n / 9, rel=0.3)
    emu.close()
    with pytest.raises(ValueError, match="columns"):
        SerialLinesGyro(ScriptedLink([]), HardwareClock(), rate_hz=10.0, columns=("speed",))
