"""A scripted exchange: a driver's protocol tested byte for byte, with no thread and no sleep.

:class:`ScriptedLink` is a :class:`~gyrocompass.devices.hardware.serial_link.Link` that plays a
list of ``(bytes the driver must send, bytes the device replies)`` pairs in order.  What the
driver writes must be exactly what the script expects next (else :class:`ScriptError`, naming
both); the reply is then there to be read.  A read that the script has no reply for ends as a
real link's would after its timeout (the same one-line ``DeviceError``), at once: the link's
own clock (:meth:`ScriptedLink.now_s`) moves on by the timeout instead, and by every
:meth:`~ScriptedLink.pause`, so a driver's deadlines are exercised without waiting.  The pty
emulators (:mod:`.vxm`, :mod:`.zaber`) stay for the contract and end-to-end tests; a script
says, for one exchange, exactly what goes over the wire.
"""

from __future__ import annotations

from collections.abc import Iterable

from gyrocompass.devices.interfaces import DeviceError


class ScriptError(AssertionError):
    """The driver sent what the script does not expect."""


class ScriptedLink:
    """A link that plays a script (see the module notes).

    Parameters
    ----------
    script : iterable of (bytes, bytes)
        Each exchange: what the driver sends, what the device replies (may be empty).
    what, port : str
        The device and port names the error lines carry.
    baud : int
        The baud rate the error lines quote.
    timeout_s : float
        The longest wait for a reply, s (on the link's own clock).
    """

    def __init__(self, script: Iterable[tuple[bytes, bytes]], *, what: str = "device", port: str = "scripted",
                 baud: int = 9600, timeout_s: float = 2.0) -> None:
        self.script = [(bytes(s), bytes(r)) for s, r in script]
        self.what, self.port, self.baud, self.timeout_s = what, port, int(baud), float(timeout_s)
        self.sent: list[bytes] = []  # every exchange sent, in order
        self._written = bytearray()  # sent but not yet a whole exchange
        self._input = bytearray()
        self._now_s = 0.0
        self._open = True

    # -- the script
    @property
    def remaining(self) -> list[tuple[bytes, bytes]]:
        """The exchanges not yet played."""
        return list(self.script)

    def check_done(self) -> None:
        """Every exchange was played and every reply read (ScriptError otherwise)."""
        if self.script:
            raise ScriptError(f"the driver stopped with {len(self.script)} exchanges unplayed, next "
                              f"{self.script[0][0]!r}")
        if self._written:
            raise ScriptError(f"the driver sent {bytes(self._written)!r} beyond the script")

    # -- the Link interface
    @property
    def is_open(self) -> bool:
        """Until :meth:`close`."""
        return self._open

    def write(self, data: bytes) -> None:
        """Take what the driver sends; each whole expected exchange queues its reply."""
        if not self._open:
            raise DeviceError(f"{self.what} on {self.port}: the port is closed")
        self._written += data
        while self.script and self._written.startswith(self.script[0][0]):
            sent, reply = self.script.pop(0)
            del self._written[: len(sent)]
            self.sent.append(sent)
            self._input += reply
        if self._written:
            expected = self.script[0][0] if self.script else b""
            if not expected.startswith(bytes(self._written)):
                raise ScriptError(f"the driver sent {bytes(self._written)!r}; the script expects "
                                  f"{expected!r}" + ("" if self.script else " (nothing: the script is over)"))

    def read_until(self, terminators: bytes, *, asked: str, timeout_s: float | None = None) -> bytes:
        """The reply up to and including the first of ``terminators``; past the timeout (on the
        link's clock) the real link's DeviceError."""
        for i, b in enumerate(self._input):
            if b in terminators:
                out = bytes(self._input[: i + 1])
                del self._input[: i + 1]
                return out
        waited = self.timeout_s if timeout_s is None else timeout_s
        self._now_s += waited
        got = bytes(self._input)
        self._input.clear()
        what = f"; it sent {got[:40]!r}" if got else "; nothing came back"
        raise DeviceError(f"{self.what} on {self.port}: no answer to {asked} within {waited:g} s{what} "
                          f"(powered? baud {self.baud}? cable?)")

    def read_some(self, timeout_s: float) -> bytes:
        """Whatever reply is queued (the clock moves on by ``timeout_s`` when none is)."""
        if not self._input:
            self._now_s += timeout_s
        out = bytes(self._input)
        self._input.clear()
        return out

    def discard_input(self) -> bytes:
        """Drop and return the queued reply."""
        out = bytes(self._input)
        self._input.clear()
        return out

    def pause(self, seconds: float) -> None:
        """Move the link's clock on; nothing sleeps."""
        self._now_s += seconds

    def now_s(self) -> float:
        """The link's clock, s."""
        return self._now_s

    def close(self) -> None:
        """Closed from now on; idempotent."""
        self._open = False
