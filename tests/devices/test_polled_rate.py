"""Host-polled acquisition keeps its rate while the experiment computes (issue 20): the sampling
runs in a process of its own, with its own interpreter lock."""

from __future__ import annotations

import sys
import time

import pytest

from gyrocompass.devices.hardware.acquisition import HardwareClock, PolledGyro, ProcessPolledGyro
from gyrocompass.devices.interfaces import DeviceError


class StubPart:
    """A part that answers at once: 0.1 deg/s, 25 degC, 1 g up (opened in the sampling process)."""

    has_accelerometer = True

    def read_rate(self):
        return 0.1, 0

    def read_temperature(self):
        return 25.0

    def read_accel_g(self):
        return 0.0, 0.0, 1.0

    def describe(self):
        return {"kind": "stub"}

    def close(self):
        pass


def open_stub():
    return StubPart()


def open_broken():
    raise DeviceError("SCC1300: no answer on SPI (MISO reads 0xffff); check power, wiring, chip select")


def _busy(seconds: float) -> int:
    """The main thread computing in Python, holding the interpreter lock all the while."""
    x = 0
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        for i in range(20000):
            x += i * i
    return x


def _rate_hz(b, t0: float, t1: float) -> float:
    inside = (b.time_s >= t0) & (b.time_s <= t1)
    return (int(inside.sum()) - 1) / (t1 - t0)


@pytest.mark.slow  # real time
def test_a_cpu_bound_main_thread_costs_the_sampling_nothing():
    # side by side in one run: the rate held while the main thread sleeps, then computes, then
    # sleeps again; the computing window is compared with the sleeping ones around it, so the
    # load other processes put on the machine counts in both (a thread of the main process,
    # sharing its interpreter lock, falls to a fraction while the main thread computes)
    clock = HardwareClock()
    g = ProcessPolledGyro(open_stub, clock, rate_hz=1000.0, range_deg_s=100.0)
    try:
        time.sleep(0.5)  # the process's start is not measured
        g.read()
        g.take_accel()
        marks = [clock.now_s()]
        time.sleep(2.0)
        marks.append(clock.now_s())
        _busy(4.0)
        marks.append(clock.now_s())
        time.sleep(2.0)
        marks.append(clock.now_s())
        time.sleep(0.2)  # the last batch arrives
        b = g.read()
        acc = g.take_accel()
    finally:
        g.close()
    idle = 0.5 * (_rate_hz(b, marks[0], marks[1]) + _rate_hz(b, marks[2], marks[3]))
    busy = _rate_hz(b, marks[1], marks[2])
    # within 25 %: on a loaded 2-core machine the computing main thread itself takes a core from
    # every other process, the sampler's included (96.8 % once beside the suite's four workers,
    # 89.9 % beside its six on a slow hour, when the idle rate itself fell to 848 Hz); a sampling
    # thread at the interpreter's default 5-ms switch interval fell to 33 % here
    assert busy >= 0.75 * idle, (busy, idle)
    assert idle == pytest.approx(1000.0, rel=0.1), idle  # and it is the rate asked for, give or take the load
    assert b.temperature_c.size >= 12 and len(acc) >= 60  # 2 Hz and 10 Hz beside it, for 8 s
    assert g.describe()["sampling"] == "a process of its own"


@pytest.mark.slow  # real time
def test_the_sampling_process_leaves_ctrl_c_to_the_run(capfd):
    # a terminal's Ctrl-C (and Ctrl-\\) reaches every process of the foreground group, the sampler
    # too: the run decides to stop (it stops the stage and writes the end record, then closes the
    # gyro); the sampler must go on until told, with no traceback of its own (it died of the
    # KeyboardInterrupt, printing one, and the rest of the run's samples were lost)
    import os
    import signal

    clock = HardwareClock()
    g = ProcessPolledGyro(open_stub, clock, rate_hz=1000.0, range_deg_s=100.0)
    try:
        time.sleep(0.3)
        g.read()
        for signum in (signal.SIGINT, signal.SIGQUIT):
            os.kill(g._proc.pid, signum)
        time.sleep(0.5)
        t0 = clock.now_s()
        time.sleep(1.0)
        b = g.read()
        assert g._proc.is_alive()
    finally:
        g.close()
    assert _rate_hz(b, t0, float(b.time_s[-1])) == pytest.approx(1000.0, rel=0.1)
    err = capfd.readouterr().err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err


def test_a_part_that_cannot_be_opened_is_its_one_line():
    with pytest.raises(DeviceError, match=r"^SCC1300: no answer on SPI"):
        ProcessPolledGyro(open_broken, HardwareClock(), rate_hz=1000.0, range_deg_s=100.0)


def test_the_thread_lowers_the_switch_interval_while_it_samples_and_restores_it():
    before = sys.getswitchinterval()
    part = StubPart()
    g = PolledGyro(part.read_rate, part.read_temperature, HardwareClock(), rate_hz=100.0, range_deg_s=100.0,
                   describe=part.describe, close=part.close, read_accel=part.read_accel_g)
    try:
        assert sys.getswitchinterval() <= 2e-4
        time.sleep(0.3)
        assert len(g.take_accel()) >= 2
    finally:
        g.close()
    assert sys.getswitchinterval() == before
