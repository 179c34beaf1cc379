"""One small SPI interface, and its transports: Linux ``spidev``, an FTDI FT232H through
``pyftdi``, and a function (an emulator in the tests).

Every transport does one full-duplex transfer under one chip select: :meth:`SpiPort.exchange`
sends ``len(data)`` bytes and returns as many.  The SCC1300-D02 needs chip select held for its
whole 32-bit frame: ``spidev``'s ``xfer2`` does that (``xfer`` would release it between bytes),
and ``pyftdi``'s ``exchange(..., duplex=True)`` does it within one call.  Both libraries are
optional (``pip install gyrocompass[spi]`` or ``[ftdi]``); a missing one is one line saying so.

Rates (not measured here: no such hardware on the test machine; figures from the sources in
``../shared/hardware/FACTS.md``): spidev costs about 0.2 ms of Python per small transfer, so a
host-polled 1 kHz is tight but possible on a Linux board; an FT232H costs a millisecond or more
per small USB transaction with reported gaps of 10 ms, so it cannot hold 1 kHz host-polled.  For
1 kHz from a PC, use the microcontroller bridge (:mod:`~gyrocompass.devices.hardware.bridge`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from gyrocompass.devices.interfaces import DeviceError


@runtime_checkable
class SpiPort(Protocol):
    """A full-duplex SPI transfer under one chip select."""

    def exchange(self, data: bytes) -> bytes:
        """Send ``data`` and return the bytes clocked in meanwhile (as many)."""
        ...

    def describe(self) -> dict[str, Any]:
        """The transport and its settings."""
        ...

    def close(self) -> None:
        """Release the device; idempotent."""
        ...


class SpidevPort:
    """Linux ``/dev/spidevB.D`` through the ``spidev`` package, SPI mode 0.

    ``spidev_module`` stands in for the package in the tests (an object with ``SpiDev``).
    """

    def __init__(self, device: str, *, speed_hz: int = 500_000, spidev_module: Any = None) -> None:
        bus, dev = _bus_and_device(device)
        if spidev_module is None:
            try:
                import spidev as spidev_module  # type: ignore[no-redef]
            except ImportError:
                raise DeviceError("the spidev transport needs the spidev package: pip install 'gyrocompass[spi]'") from None
        self.device, self.speed_hz = device, int(speed_hz)
        self._dev = spidev_module.SpiDev()
        try:
            self._dev.open(bus, dev)
        except OSError as exc:
            raise DeviceError(f"SPI {device}: cannot open ({exc.strerror or exc}; is SPI enabled, and may this user "
                              "open it (group 'spi')?)") from None
        self._dev.mode = 0
        self._dev.bits_per_word = 8
        self._dev.max_speed_hz = self.speed_hz

    def exchange(self, data: bytes) -> bytes:
        """One transfer; chip select held throughout (``xfer2``)."""
        if self._dev is None:
            raise DeviceError(f"SPI {self.device}: closed")
        try:
            return bytes(self._dev.xfer2(list(data)))
        except OSError as exc:
            raise DeviceError(f"SPI {self.device}: transfer failed ({exc})") from None

    def describe(self) -> dict[str, Any]:
        """Transport, device and clock."""
        return {"transport": "spidev", "device": self.device, "speed_hz": self.speed_hz, "mode": 0}

    def close(self) -> None:
        """Close the device; idempotent."""
        dev, self._dev = self._dev, None
        if dev is not None:
            dev.close()


def _bus_and_device(device: str) -> tuple[int, int]:
    """``/dev/spidev0.1`` (or ``0.1``) to (0, 1)."""
    tail = device.rsplit("spidev", 1)[-1]
    try:
        bus, dev = tail.split(".")
        return int(bus), int(dev)
    except ValueError:
        raise DeviceError(f"SPI device {device!r} is not of the form /dev/spidevB.D") from None


class FtdiPort:
    """One chip select of an FTDI FT232H (or another MPSSE chip) through ``pyftdi``, SPI mode 0.

    :meth:`open` gives a port per chip select, sharing one controller (the gyro's and the
    accelerometer's ports are two chip selects of one FT232H); the controller is released when
    the last of them closes.  ``spi_module`` stands in for ``pyftdi.spi`` in the tests.
    """

    def __init__(self, controller: Any, shared: list[int], url: str, cs: int, speed_hz: int) -> None:
        self._ctrl, self._shared, self.url, self.cs, self.speed_hz = controller, shared, url, cs, speed_hz
        self._port: Any = controller.get_port(cs=cs, freq=speed_hz, mode=0)

    @staticmethod
    def open(url: str, chip_selects: list[int], *, speed_hz: int = 500_000, spi_module: Any = None) -> list[FtdiPort]:
        """Ports on chip selects ``chip_selects`` of the device at ``url``.

        Raises
        ------
        DeviceError
            pyftdi missing, or the device cannot be opened (one line).
        """
        if spi_module is None:
            try:
                from pyftdi import spi as spi_module  # type: ignore[no-redef]
            except ImportError:
                raise DeviceError("the ftdi transport needs the pyftdi package: pip install 'gyrocompass[ftdi]'") from None
        ctrl = spi_module.SpiController(cs_count=max(chip_selects) + 1, turbo=False)  # turbo off: no stray clocks
        try:
            ctrl.configure(url)
        except Exception as exc:  # pyftdi raises USBError, ValueError, FtdiError...
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise DeviceError(f"FTDI {url}: cannot open ({text})") from None
        shared = [len(chip_selects)]
        return [FtdiPort(ctrl, shared, url, cs, int(speed_hz)) for cs in chip_selects]

    def exchange(self, data: bytes) -> bytes:
        """One full-duplex transfer under this chip select."""
        if self._port is None:
            raise DeviceError(f"FTDI {self.url}: closed")
        try:
            return bytes(self._port.exchange(data, duplex=True))
        except Exception as exc:
            raise DeviceError(f"FTDI {self.url}: transfer failed ({exc})") from None

    def describe(self) -> dict[str, Any]:
        """Transport, URL, chip select and clock."""
        return {"transport": "ftdi", "url": self.url, "cs": self.cs, "speed_hz": self.speed_hz, "mode": 0}

    def close(self) -> None:
        """Release this chip select, and the device with the last one; idempotent."""
        if self._port is not None:
            self._port = None
            self._shared[0] -= 1
            if self._shared[0] == 0:
                self._ctrl.terminate()


class FunctionPort:
    """A port whose other end is a function (an emulated part)."""

    def __init__(self, exchange: Callable[[bytes], bytes], name: str = "emulated") -> None:
        self._exchange, self.name = exchange, name

    def exchange(self, data: bytes) -> bytes:
        """The function's answer."""
        return self._exchange(data)

    def describe(self) -> dict[str, Any]:
        """Its name."""
        return {"transport": "function", "name": self.name}

    def close(self) -> None:
        """Nothing to release."""
