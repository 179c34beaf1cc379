"""The SPI transports with the emulated part behind them: spidev (a stand-in module with
spidev's calls) and an FT232H through pyftdi (a stand-in controller whose calls are checked
against the installed pyftdi's own signatures), then the host-polled acquisition thread."""

from __future__ import annotations

import inspect
import time

import numpy as np
import pytest

from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator
from gyrocompass.devices.hardware.acquisition import HardwareClock, PolledGyro
from gyrocompass.devices.hardware.scc1300 import SCC1300
from gyrocompass.devices.hardware.spi import FtdiPort, SpidevPort
from gyrocompass.devices.interfaces import DeviceError


def _emu():
    return SCC1300Emulator(rate_deg_s=lambda t: -0.5, powered_at_s=0.0, startup_s=0.0)


class FakeSpidev:
    """spidev's module surface: SpiDev() with open(bus, dev), mode, bits_per_word, max_speed_hz,
    xfer2(list of ints) -> list of ints, close()."""

    def __init__(self, emu):
        self.emu, self.opened, self.transfers = emu, [], 0
        outer = self

        class SpiDev:
            def open(self, bus, dev):
                outer.opened.append((bus, dev))

            def xfer2(self, values):
                assert isinstance(values, list) and all(0 <= v < 256 for v in values)
                assert outer.dev.mode == 0 and outer.dev.bits_per_word == 8
                outer.transfers += 1
                return list(outer.emu.exchange(bytes(values)))

            def close(self):
                outer.closed = True

        def make():
            outer.dev = SpiDev()
            return outer.dev

        self.SpiDev = make


def test_spidev_holds_the_frame_in_one_transfer():
    fake = FakeSpidev(_emu())
    port = SpidevPort("/dev/spidev1.2", speed_hz=400_000, spidev_module=fake)
    assert fake.opened == [(1, 2)] and fake.dev.max_speed_hz == 400_000
    part = SCC1300(port)
    part.start(power_up_s=0.0)
    before = fake.transfers
    rate, flags = part.read_rate()
    assert fake.transfers == before + 1  # 32 bits under one chip select: one xfer2
    assert rate == -0.5 and flags == 0
    port.close()
    with pytest.raises(DeviceError, match="form /dev/spidevB.D"):
        SpidevPort("/dev/spi", spidev_module=fake)


def test_ftdi_calls_match_pyftdi():
    spi = pytest.importorskip("pyftdi.spi")
    real_ctrl, real_port = spi.SpiController, spi.SpiPort
    emu = _emu()
    calls = []

    class Port:
        def __init__(self, cs):
            self.cs = cs

        def exchange(self, out, readlen=0, start=True, stop=True, duplex=False, droptail=0):
            inspect.signature(real_port.exchange).bind(None, out, duplex=duplex)
            assert duplex
            return emu.exchange(out) if self.cs == 0 else emu.exchange_accel(out)

    class Controller:
        def __init__(self, *args, **kwargs):
            inspect.signature(real_ctrl.__init__).bind(None, *args, **kwargs)
            calls.append(("init", kwargs))

        def configure(self, url, **kwargs):
            inspect.signature(real_ctrl.configure).bind(None, url, **kwargs)
            calls.append(("configure", url))

        def get_port(self, *args, **kwargs):
            inspect.signature(real_ctrl.get_port).bind(None, *args, **kwargs)
            return Port(kwargs["cs"])

        def terminate(self):
            calls.append(("terminate",))

    class Module:
        SpiController = Controller

    gyro, accel = FtdiPort.open("ftdi://ftdi:232h/1", [0, 1], spi_module=Module)
    assert calls[0] == ("init", {"cs_count": 2, "turbo": False})
    part = SCC1300(gyro, accel)
    part.start(power_up_s=0.0)
    assert part.read_rate() == (-0.5, 0) and part.read_accel_g() == pytest.approx((0.0, 0.0, 1.0))
    gyro.close()
    assert ("terminate",) not in calls  # the accelerometer still holds the device
    accel.close()
    assert calls[-1] == ("terminate",)


def test_ftdi_that_cannot_open_is_one_line():
    class Controller:
        def __init__(self, **kw):
            pass

        def configure(self, url):
            raise ValueError("No USB device matches URL ftdi://ftdi:232h/1\nmore")

    class Module:
        SpiController = Controller

    with pytest.raises(DeviceError, match=r"^FTDI ftdi://ftdi:232h/1: cannot open \(No USB device matches URL"):
        FtdiPort.open("ftdi://ftdi:232h/1", [0], spi_module=Module)


@pytest.mark.slow  # real time: a rate held over 1.2 s of the wall clock (the real-time group's)
def test_host_polled_acquisition_thread():
    emu = _emu()
    fake = FakeSpidev(emu)
    part = SCC1300(SpidevPort("/dev/spidev0.0", spidev_module=fake))
    part.start(power_up_s=0.0)
    emu.s_ok_fail_every = 100
    g = PolledGyro(part.read_rate, part.read_temperature, HardwareClock(), rate_hz=500.0, temperature_rate_hz=2.0,
                   range_deg_s=100.0, describe=part.describe, close=part.close)
    time.sleep(1.2)
    g.close()
    b = g.read()  # everything, the last samples included
    st = g.acquisition()
    assert st["samples"] == b.n and 450 <= b.n <= 650
    assert st["achieved_rate_hz"] == pytest.approx(500.0, rel=0.1)
    assert np.all(np.diff(b.time_s) > 0) and b.temperature_c.size >= 2
    assert st["flagged"].get("status not ok", 0) == np.count_nonzero(b.flags) > 0
    assert g.describe()["path"] == "host-polled"


def test_a_transport_that_fails_mid_stream_ends_reads_in_one_line():
    emu = _emu()
    part = SCC1300(SpidevPort("/dev/spidev0.0", spidev_module=FakeSpidev(emu)))
    part.start(power_up_s=0.0)
    n = {"k": 0}

    def flaky():
        n["k"] += 1
        if n["k"] > 50:
            raise DeviceError("SPI /dev/spidev0.0: transfer failed ([Errno 5] Input/output error)")
        return part.read_rate()

    g = PolledGyro(flaky, part.read_temperature, HardwareClock(), rate_hz=500.0, range_deg_s=100.0,
                   describe=part.describe, close=part.close)
    got, failure = 0, None
    deadline = time.monotonic() + 30.0  # 0.1 s unloaded; a loaded machine may take far longer
    while failure is None and time.monotonic() < deadline:
        try:
            got += g.read().n
        except DeviceError as exc:
            failure = str(exc)
        time.sleep(0.02)
    g.close()
    assert got == 50  # what came before the failure is handed over, whatever the timing
    assert failure is not None and "transfer failed" in failure


@pytest.mark.slow  # real time: the polling thread
def test_the_polled_accelerometer_hands_its_readings_to_a_dwell():
    # the part's accelerometer on its own SPI port, polled at 10 Hz beside the rate: a dwell's
    # block gets every reading taken during it, time-stamped on the rig's clock
    from gyrocompass.devices.hardware.acquisition import StreamAccelerometer

    emu = _emu()

    class AccelPort:  # the part's second SPI port: its accelerometer's frames
        exchange = staticmethod(emu.exchange_accel)

    part = SCC1300(SpidevPort("/dev/spidev0.0", spidev_module=FakeSpidev(emu)),
                   SpidevPort("/dev/spidev0.1", spidev_module=FakeSpidev(AccelPort())))
    part.start(power_up_s=0.0)
    clock = HardwareClock()
    g = PolledGyro(part.read_rate, part.read_temperature, clock, rate_hz=200.0, range_deg_s=100.0,
                   describe=part.describe, close=part.close, read_accel=part.read_accel_g, accel_rate_hz=10.0)
    try:
        accel = StreamAccelerometer(g, clock)
        t0 = clock.now_s()
        got = accel.readings_g(1.0)
        t1 = clock.now_s()
    finally:
        g.close()
    assert got.shape[1] == 4 and 8 <= got.shape[0] <= 12  # 10 Hz for a second
    # stamped when asked for, handed over when it came: one taken up to a period (0.1 s) before
    # the wait may arrive in it (seen under load), none after it
    assert np.all((got[:, 0] >= t0 - 0.1) & (got[:, 0] <= t1)) and np.all(np.diff(got[:, 0]) > 0)
    assert got[:, 1:] == pytest.approx(np.tile([0.0, 0.0, 1.0], (got.shape[0], 1)), abs=1e-3)  # level, at rest


def test_an_accelerometer_that_sends_nothing_is_one_line():
    from gyrocompass.devices.hardware.acquisition import StreamAccelerometer

    class Silent:
        def take_accel(self):
            return []

    class Clock:
        def now_s(self):
            return 0.0

        def sleep(self, _s):
            pass

    with pytest.raises(DeviceError, match=r"^no accelerometer reading in 0.5 s \(is the accelerometer wired\?\)$"):
        StreamAccelerometer(Silent(), Clock()).readings_g(0.5)
