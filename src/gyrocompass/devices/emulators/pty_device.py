"""A device on a pseudo-terminal: the driver opens its path with pyserial as it would a real port.

:class:`PtyDevice` owns the master side of a pty and answers on a thread; a subclass implements
:meth:`PtyDevice.on_bytes` (what arrived) and :meth:`PtyDevice.tick` (time passing).  The faults a
real serial device shows are switched on at any time through :attr:`PtyDevice.fault`:

- ``"silent"``: input is swallowed and nothing is answered (a controller that hung);
- ``"garbage"``: every answer is replaced by line noise of the same length (wrong baud, noise);
- ``"late"``: every answer leaves :attr:`PtyDevice.late_s` seconds after it was due;
- :meth:`PtyDevice.vanish`: the pty is closed (a USB adapter pulled out).
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty


class PtyDevice:
    """The master side of a pty, answered on a daemon thread (see the module notes)."""

    #: seconds between two calls of :meth:`tick`
    tick_s = 0.002

    def __init__(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline until pyserial configures it
        self.port = os.ttyname(self._slave)
        self.fault: str | None = None
        self.late_s = 0.0
        self.received = bytearray()
        self._out: list[tuple[float, bytes]] = []
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._garbage = 0x5A
        self._thread = threading.Thread(target=self._loop, name=f"{type(self).__name__} {self.port}", daemon=True)
        self._thread.start()

    # -- for subclasses
    def on_bytes(self, data: bytes) -> None:
        """Handle what the driver sent (called on the device's thread, under its lock)."""
        raise NotImplementedError

    def tick(self, now_s: float) -> None:
        """Let time pass (motion, timers); called every :attr:`tick_s` under the lock."""

    def send(self, data: bytes) -> None:
        """Queue an answer (subject to the fault)."""
        if self.fault == "silent":
            return
        if self.fault == "garbage":
            junk = bytearray()
            for _ in data:
                self._garbage = (self._garbage * 73 + 41) % 251
                junk.append(0x80 | self._garbage % 0x7F)
            data = bytes(junk)
        due = time.monotonic() + (self.late_s if self.fault == "late" else 0.0)
        self._out.append((due, data))

    # -- the thread
    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], self.tick_s)
            except (OSError, ValueError):
                return
            with self._lock:
                if ready:
                    try:
                        data = os.read(self._master, 4096)
                    except OSError:
                        return
                    self.received += data
                    if self.fault != "silent":
                        self.on_bytes(data)
                self.tick(time.monotonic())
                now = time.monotonic()
                while self._out and self._out[0][0] <= now:
                    _, data = self._out.pop(0)
                    try:
                        os.write(self._master, data)
                    except OSError:
                        return

    def vanish(self) -> None:
        """Close the pty under the driver's feet (an adapter unplugged)."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1

    def close(self) -> None:
        """Stop the thread and close the pty; idempotent."""
        if self._master >= 0:
            self.vanish()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
