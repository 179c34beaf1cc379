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


@pytest.mark.slow  # real time
def test_a_cpu_bound_main_thread_costs_the_sampling_nothing():
    clock = HardwareClock()
    g = ProcessPolledGyro(open_stub, clock, rate_hz=1000.0, range_deg_s=100.0)
    try:
        time.sleep(0.5)  # the process's start is not measured
        g.read()
        g.take_accel()
        t0 = clock.now_s()
        _busy(4.0)
        t1 = clock.now_s()
        time.sleep(0.2)  # the last batch arrives
        b = g.read()
        acc = g.take_accel()
    finally:
        g.close()
    inside = (b.time_s >= t0) & (b.time_s <= t1)
    rate_hz = (int(inside.sum()) - 1) / (t1 - t0)
    assert rate_hz == pytest.approx(1000.0, rel=0.02), rate_hz
    assert b.temperature_c.size >= 8 and len(acc) >= 40  # 2 Hz and 10 Hz beside it
    assert g.describe()["sampling"] == "a process of its own"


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
