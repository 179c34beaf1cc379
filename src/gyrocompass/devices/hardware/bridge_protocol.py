"""The frames of the microcontroller bridge: pure encode/decode, no I/O.

The bridge samples the SCC1300-D02 on a hardware timer and streams one frame per sample over USB
serial (little-endian)::

    offset size  field
    0      2     magic 0xA5 0x5A
    2      2     seq        sample counter, wraps at 65536
    4      4     t_us       the bridge's microsecond clock at the sample, wraps at 2**32
    8      2     status     the gyro's status word (MISO during the RATE_X command word)
    10     2     rate       the RATE_X data word, as the part sent it (parity and S_OK in it)
    12     2     temp       the latest TEMP data word
    14     1     fresh      bit 0: temp was read for this frame; bit 1: accel was read
    15     6     ax, ay, az the accelerometer, int16 LSB (the latest reading)
    21     2     crc        CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over bytes 0..20

23 bytes a sample: 23 kB/s at 1 kHz, well within USB full speed.  The host finds frames by the
magic, checks the CRC (a corrupted frame is counted and skipped, and the search resumes at the
next byte), and tells dropped frames (a jump in ``seq``) from duplicates (``seq`` again).
Commands to the bridge are single bytes: ``I`` identify (one ASCII line back, ending LF), ``S``
status (one line), ``G`` start streaming, ``H`` halt.

The identity line is ``gyrocompass-bridge <version> <part> key=value ...``.  Version 2 of the
firmware says ``t_bits=32`` (its time stamps are a 32-bit microsecond count of its own) and the
outcome of the part's start-up (``startup=ok|failed``, ``status_word``, ``resets``).  A line
without ``t_bits`` is version 1's, whose stamps were the RP2040's raw ``time.ticks_us()``, which
wraps at 2**30: :class:`TickUnwrapper` unwraps either period.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

MAGIC = b"\xa5\x5a"
_BODY = struct.Struct("<2sHIHHHB3h")
FRAME_SIZE = _BODY.size + 2
FRESH_TEMP = 1
FRESH_ACCEL = 2
IDENTIFY, GO, HALT = b"I", b"G", b"H"
IDENT_PREFIX = "gyrocompass-bridge"


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data``."""
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class BridgeFrame:
    """One decoded frame (see the module notes)."""

    seq: int
    t_us: int
    status: int
    rate: int
    temp: int
    fresh: int
    accel: tuple[int, int, int]


def encode_frame(f: BridgeFrame) -> bytes:
    """The 23 bytes of a frame."""
    body = _BODY.pack(MAGIC, f.seq & 0xFFFF, f.t_us & 0xFFFFFFFF, f.status, f.rate, f.temp, f.fresh, *f.accel)
    return body + struct.pack("<H", crc16(body))


class FrameDecoder:
    """Frames out of a byte stream, counting CRC failures and skipped bytes.

    A damaged frame can cost more than one CRC failure (the search resumes inside it and may find
    a magic in its payload); the frames lost are told by the gaps in ``seq``, not by this count.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.crc_failures = 0
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[BridgeFrame]:
        """Every whole, intact frame in what has arrived so far."""
        self._buf += data
        out: list[BridgeFrame] = []
        while True:
            i = self._buf.find(MAGIC)
            if i < 0:
                keep = 1 if self._buf.endswith(MAGIC[:1]) else 0
                self.skipped_bytes += len(self._buf) - keep
                del self._buf[: len(self._buf) - keep]
                return out
            if i:
                self.skipped_bytes += i
                del self._buf[:i]
            if len(self._buf) < FRAME_SIZE:
                return out
            raw = bytes(self._buf[:FRAME_SIZE])
            if struct.unpack_from("<H", raw, FRAME_SIZE - 2)[0] != crc16(raw[:-2]):
                self.crc_failures += 1
                del self._buf[:1]  # resynchronise from the next byte
                continue
            _m, seq, t_us, status, rate, temp, fresh, ax, ay, az = _BODY.unpack_from(raw)
            out.append(BridgeFrame(seq, t_us, status, rate, temp, fresh, (ax, ay, az)))
            del self._buf[:FRAME_SIZE]


def parse_identity(line: str) -> dict[str, str]:
    """The ``key=value`` words of an identity or status line."""
    return dict(w.split("=", 1) for w in line.split() if "=" in w)


class TickUnwrapper:
    """A wrapping microsecond count made monotonic: seconds since the first stamp's zero.

    Consecutive stamps must lie less than half the period apart (at 1 kHz they are a millisecond
    apart, the period 17.9 min or 71.6 min).

    Parameters
    ----------
    bits : int
        The count's width: it wraps at ``2**bits``.
    """

    def __init__(self, bits: int = 32) -> None:
        if not 16 <= bits <= 64:
            raise ValueError(f"bits={bits} must be within 16..64")
        self.period = 1 << bits
        self._wraps = 0
        self._last: int | None = None

    def seconds(self, t_us: int) -> float:
        """The stamp ``t_us`` (0 <= t_us < 2**bits) in seconds, wraps counted."""
        t = int(t_us) % self.period
        if self._last is not None and t < self._last - self.period // 2:
            self._wraps += 1
        self._last = t
        return (t + self._wraps * self.period) * 1e-6


class SequenceTracker:
    """The 16-bit sequence numbers of the frames: what each new frame says about the link."""

    def __init__(self) -> None:
        self._last: int | None = None

    def next(self, seq: int) -> int:
        """How many frames were lost before this one (0 for the next in line), or -1 for a
        duplicate or an out-of-order frame (which is then not taken)."""
        if self._last is None:
            self._last = seq & 0xFFFF
            return 0
        d = (seq - self._last) & 0xFFFF
        if d == 0 or d >= 0x8000:
            return -1
        self._last = seq & 0xFFFF
        return d - 1
