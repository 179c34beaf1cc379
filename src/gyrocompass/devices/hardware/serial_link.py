"""A serial port with deadlines: every read ends by a stated time, every failure is one line.

The serial drivers (the stages, the bridge and line gyros) talk through a :class:`Link` they are
given, never a port they open: :class:`SerialLink` is the real one; the scripted link of
:mod:`gyrocompass.devices.emulators.scripted` plays a list of (bytes sent, bytes replied) pairs,
so a driver's protocol is tested byte for byte with no thread and no sleep.  The link also keeps
the time the drivers wait by (:meth:`SerialLink.pause`, :meth:`SerialLink.now_s`).

:class:`SerialLink` opens a port with pyserial
(``serial.serial_for_url``, so a device path, ``COM3`` or a pyserial URL such as ``loop://`` all
work) and turns pyserial's and the OS's errors into :class:`~gyrocompass.devices.interfaces.DeviceError`
lines that say what to check (the port's name, its permissions, the baud rate, the cable).
"""

from __future__ import annotations

import errno
import time
from collections.abc import Callable
from typing import Protocol, TypeVar

import serial

from gyrocompass.devices.interfaces import DeviceError

try:  # POSIX: pyserial's flush() and settings call termios, whose error is not an OSError
    import termios

    _TERMIOS_ERRORS: tuple[type[BaseException], ...] = (termios.error,)
except ImportError:  # pragma: no cover - Windows
    _TERMIOS_ERRORS = ()

#: everything a port that vanishes under pyserial can raise: its own exception, the OS's, termios',
#: and the TypeError/AttributeError pyserial lets out when its file descriptor is gone mid-call
PORT_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, TypeError, AttributeError,
                                                 *_TERMIOS_ERRORS)


def open_serial(port: str, baud: int, *, what: str) -> serial.SerialBase:
    """Open ``port`` at ``baud`` 8N1, reads non-blocking (the link keeps its own deadlines).

    Raises
    ------
    DeviceError
        One line naming the port and what to check.
    """
    try:
        return serial.serial_for_url(port, baudrate=baud, bytesize=8, parity="N", stopbits=1, timeout=0.05,
                                     write_timeout=2.0, exclusive=True if not port.startswith(("loop:", "socket:")) else None)
    except serial.SerialException as exc:
        err = getattr(exc, "errno", None)
        text = str(exc)
        if err == errno.EACCES or "Permission denied" in text:
            hint = "permission denied: add your user to the port's group (often 'dialout') and log in again"
        elif err == errno.ENOENT or "No such file" in text or "could not open port" in text and "FileNotFound" in text:
            hint = "no such port: check the cable and the name (ls /dev/ttyUSB* /dev/ttyACM*)"
        elif err in (errno.EBUSY, errno.EAGAIN) or "lock" in text.lower():
            hint = "the port is in use by another program"
        elif err == errno.ENOTTY or "Inappropriate ioctl" in text:
            hint = "not a serial port: a file or a device that is no terminal (ls /dev/ttyUSB* /dev/ttyACM*)"
        else:
            hint = text.splitlines()[0] if text else type(exc).__name__
        raise DeviceError(f"{what} on {port}: cannot open the port ({hint})") from None
    except (OSError, ValueError) as exc:
        raise DeviceError(f"{what} on {port}: cannot open the port ({exc})") from None


class Link(Protocol):
    """What a serial driver needs of its connection: bytes both ways, every wait bounded, and the
    time it waits by."""

    port: str
    baud: int
    what: str
    timeout_s: float

    @property
    def is_open(self) -> bool:
        """Whether the connection is still open."""
        ...

    def write(self, data: bytes) -> None:
        """Send ``data`` (DeviceError when it cannot)."""
        ...

    def read_until(self, terminators: bytes, *, asked: str, timeout_s: float | None = None) -> bytes:
        """Bytes up to and including the first of ``terminators`` (DeviceError past the timeout)."""
        ...

    def read_some(self, timeout_s: float) -> bytes:
        """What has arrived, waiting up to ``timeout_s`` for the first byte."""
        ...

    def discard_input(self) -> bytes:
        """Drop and return what was received and not read."""
        ...

    def pause(self, seconds: float) -> None:
        """Let ``seconds`` pass (a device's settling between commands)."""
        ...

    def now_s(self) -> float:
        """A monotonic time, s, for the driver's deadlines."""
        ...

    def close(self) -> None:
        """Close; idempotent, never raises."""
        ...


class SerialLink:
    """Bytes to and from one device, every wait bounded.

    Parameters
    ----------
    port : str
        The device path or pyserial URL.
    baud : int
        The baud rate.
    what : str
        The device's name in error lines (``"VXM"``).
    timeout_s : float
        The longest wait for a reply, s.
    """

    def __init__(self, port: str, baud: int, *, what: str, timeout_s: float = 2.0) -> None:
        self.port, self.baud, self.what, self.timeout_s = port, int(baud), what, float(timeout_s)
        self._ser: serial.SerialBase | None = open_serial(port, self.baud, what=what)
        self._pending = bytearray()

    def _fail(self, doing: str, exc: BaseException | None = None) -> DeviceError:
        detail = f" ({str(exc).splitlines()[0]})" if exc is not None and str(exc) else ""
        return DeviceError(f"{self.what} on {self.port}: {doing}{detail}")

    @property
    def is_open(self) -> bool:
        """Whether the port is still open."""
        return self._ser is not None

    def pause(self, seconds: float) -> None:
        """Sleep ``seconds``."""
        time.sleep(seconds)

    def now_s(self) -> float:
        """``time.monotonic()``, s."""
        return time.monotonic()

    def write(self, data: bytes) -> None:
        """Send ``data``; DeviceError if the port is gone or the write does not finish."""
        if self._ser is None:
            raise self._fail("the port is closed")
        try:
            self._ser.write(data)
            self._drain()
        except serial.SerialTimeoutException:
            raise self._fail(f"sending {data!r} did not finish within 2 s (flow control? cable?)") from None
        except PORT_ERRORS as exc:
            raise self._fail("the port vanished while sending (adapter unplugged?)", exc) from None

    def _drain(self) -> None:
        """Wait until what was written has gone out (``tcdrain``).  A signal that lands during the
        wait (Ctrl-C, a stop signal whose handler then ends the run cleanly, a profiler) breaks it
        off with EINTR, which termios does not retry as the OS calls of Python do: the wait is
        taken up again, within the write's own 2 s, rather than reported as a port that vanished."""
        assert self._ser is not None
        deadline = time.monotonic() + 2.0
        while True:
            try:
                self._ser.flush()
                return
            except PORT_ERRORS as exc:
                code = exc.errno if isinstance(exc, OSError) else (exc.args[0] if exc.args else None)
                if code != errno.EINTR:
                    raise
                if time.monotonic() >= deadline:
                    raise serial.SerialTimeoutException("the wait for the write kept being interrupted") from None
                time.sleep(0.005)  # a storm of signals is not spun through

    def _fill(self, until: float) -> bool:
        """Read what has arrived (waiting up to ``until``); False when nothing came."""
        assert self._ser is not None
        while True:
            try:
                chunk = self._ser.read(max(1, self._ser.in_waiting or 1))
            except PORT_ERRORS as exc:
                raise self._fail("the port vanished while reading (adapter unplugged?)", exc) from None
            if chunk:
                self._pending += chunk
                return True
            if time.monotonic() >= until:
                return False

    def read_some(self, timeout_s: float) -> bytes:
        """What has arrived, waiting up to ``timeout_s`` for the first byte (b"" if none came)."""
        if self._ser is None:
            raise self._fail("the port is closed")
        if not self._pending:
            self._fill(time.monotonic() + timeout_s)
        out = bytes(self._pending)
        self._pending.clear()
        return out

    def discard_input(self) -> bytes:
        """Drop and return everything received so far and not yet read."""
        if self._ser is None:
            return b""
        try:
            while self._ser.in_waiting:
                self._pending += self._ser.read(self._ser.in_waiting)
        except PORT_ERRORS as exc:
            raise self._fail("the port vanished while reading (adapter unplugged?)", exc) from None
        out = bytes(self._pending)
        self._pending.clear()
        return out

    def read_until(self, terminators: bytes, *, asked: str, timeout_s: float | None = None) -> bytes:
        """Bytes up to and including the first of ``terminators`` (any one byte of it).

        Raises
        ------
        DeviceError
            When none arrives within the timeout: the line names ``asked`` and what did arrive.
        """
        if self._ser is None:
            raise self._fail("the port is closed")
        until = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while True:
            for i, b in enumerate(self._pending):
                if b in terminators:
                    out = bytes(self._pending[: i + 1])
                    del self._pending[: i + 1]
                    return out
            if not self._fill(until) and time.monotonic() >= until:
                got = bytes(self._pending)
                self._pending.clear()
                waited = self.timeout_s if timeout_s is None else timeout_s
                what = f"; it sent {got[:40]!r}" if got else "; nothing came back"
                raise self._fail(f"no answer to {asked} within {waited:g} s{what} (powered? baud {self.baud}? cable?)")

    def close(self) -> None:
        """Close the port; idempotent, never raises."""
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except PORT_ERRORS:
                pass


T = TypeVar("T")


def on_port(build: Callable[[SerialLink], T], port: str, baud: int, *, what: str, timeout_s: float) -> T:
    """A driver built on a :class:`SerialLink` opened on ``port``; the port is closed again if
    the driver cannot be built (its handshake failed)."""
    link = SerialLink(port, baud, what=what, timeout_s=timeout_s)
    try:
        return build(link)
    except BaseException:
        link.close()
        raise


def wait_for_rest(is_moving: Callable[[], bool], *, stop: Callable[[], None], kill: Callable[[], None],
                  timeout_s: float, what: str, count: Callable[[], int], target: int | None, link: Link) -> None:
    """Poll a controller until its motion ends, then check the count it reads back (the
    deadline and the polls on the ``link``'s time).

    Past ``timeout_s`` the stage is stopped; a failed poll stops it too; Ctrl-C kills it.

    Raises
    ------
    DeviceError
        Still moving after ``timeout_s``, no answer, or a count other than ``target`` (a stall,
        a kill at the front panel, a controller reset).
    """
    deadline = link.now_s() + timeout_s
    overdue = False
    try:
        while is_moving():
            if link.now_s() > deadline:
                overdue = True
                break
            link.pause(0.02)
    except KeyboardInterrupt:
        kill()
        raise
    except DeviceError:
        stop()
        raise
    if overdue:
        stop()
        raise DeviceError(f"{what}: still moving after {timeout_s:g} s; stopped it")
    if target is not None:
        got = count()
        if got != target:
            raise DeviceError(f"{what}: stopped at {got} steps, not the commanded {target} (stalled, killed or reset?)")
