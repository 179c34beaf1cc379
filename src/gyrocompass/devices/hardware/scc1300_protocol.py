"""The SCC1300-D02's SPI frames, encoded and decoded: pure functions, no I/O.

From Murata's technical note TN92 "SPI communication with SCC1300" and the data sheet, as
gathered in ``../shared/hardware/FACTS.md``:

Gyro port (SPI mode 0): a frame is 32 bits under one chip select, a 16-bit command word then a
16-bit data word.  The command word is ``address << 3 | rw << 2 | parity`` (bit 1 is 0), with odd
parity over the whole word; the dummy data word of a read carries odd parity too (``0x0001``).
The part answers the status during the command word and the data during the second word.  The
rate word holds a 14-bit two's-complement value in bits 15..2, S_OK in bit 1, parity in bit 0;
the D02 gives 50 LSB per deg/s (the D04 18).  Registers: RATE_X 0x00, IC_ID 0x07 (writing bit 1
resets the part), STATUS 0x08 (S_OK bit 1, LOOPF_OK bit 2), TEMP 0x0A.

The paper's table 2 gives the SCC1300's quantisation as 0.05 deg/s; 50 LSB per deg/s is
0.02 deg/s per LSB.  The driver uses the data sheet's 50 LSB per deg/s; the rig file can set
``sensitivity_lsb_per_deg_s`` for another figure.

Temperature: the one conversion found (``(raw14 + 3250) / 65`` degC, from a peer library that
calls itself untested) is **not confirmed** by the documentation at hand; the driver uses it by
default, says so in its description, and the rig file sets ``temp_offset_lsb`` and
``temp_lsb_per_c``.

Accelerometer port (its own chip select): 8-bit registers, a frame of an address byte
``address << 2 | rw << 1 | parity`` (odd parity) and a data byte; X/Y/Z as LSB/MSB pairs at
0x04..0x09, 1800 LSB per g on the D02 (650 on the D04).
"""

from __future__ import annotations

from gyrocompass.core.records.samples import FLAG_LOOP, FLAG_PARITY, FLAG_STATUS

RATE_X = 0x00
IC_ID = 0x07
STATUS = 0x08
TEMP = 0x0A
#: STATUS bits
S_OK_BIT = 1 << 1
LOOPF_OK_BIT = 1 << 2
#: writing this to IC_ID resets the part
SOFT_RESET = 1 << 1
#: the read dummy word: odd parity over zeros
DUMMY = 0x0001
D02_LSB_PER_DEG_S = 50.0
D02_RANGE_DEG_S = 100.0
#: the unconfirmed temperature conversion (see the module notes)
TEMP_OFFSET_LSB = 3250.0
TEMP_LSB_PER_C = 65.0

ACC_REVID = 0x00
ACC_CTRL = 0x01
ACC_STATUS = 0x02
ACC_RESET = 0x03
ACC_X_LSB = 0x04
ACC_INT_STATUS = 0x16
ACC_ID = 0x27
D02_ACC_LSB_PER_G = 1800.0


def parity_ok(word: int, bits: int = 16) -> bool:
    """Whether ``word`` (``bits`` wide) has an odd number of ones."""
    return bin(word & ((1 << bits) - 1)).count("1") % 2 == 1


def with_parity(word: int, bits: int = 16) -> int:
    """``word`` with bit 0 set or cleared so that the whole word has odd parity."""
    w = word & ((1 << bits) - 1) & ~1
    return w | (0 if parity_ok(w, bits) else 1)


def gyro_command(address: int, *, write: bool = False) -> int:
    """The 16-bit command word for ``address`` (0..31)."""
    if not 0 <= address < 32:
        raise ValueError(f"address {address:#x} is out of range")
    return with_parity((address << 3) | (int(write) << 2))


def gyro_frame(address: int, *, write_data: int | None = None) -> bytes:
    """The 4 bytes of a gyro frame: command word, then the dummy (read) or the data word (write:
    ``data << 1 | parity``)."""
    cmd = gyro_command(address, write=write_data is not None)
    second = DUMMY if write_data is None else with_parity((write_data & 0x7FFF) << 1)
    return cmd.to_bytes(2, "big") + second.to_bytes(2, "big")


def split_frame(miso: bytes) -> tuple[int, int]:
    """The two 16-bit words the part answered: (status word, data word)."""
    if len(miso) != 4:
        raise ValueError(f"an SCC1300 gyro frame is 4 bytes, got {len(miso)}")
    return int.from_bytes(miso[:2], "big"), int.from_bytes(miso[2:], "big")


def decode_rate_word(word: int) -> tuple[int, bool, bool]:
    """(value in LSB, S_OK, parity ok) of a RATE_X data word."""
    raw = word & 0xFFFF
    value = (raw - 0x10000 if raw & 0x8000 else raw) >> 2
    return value, bool(raw & S_OK_BIT), parity_ok(raw)


def encode_rate_word(value_lsb: int, *, s_ok: bool = True) -> int:
    """The RATE_X data word for a value (clipped to the 14-bit range)."""
    v = max(-8192, min(8191, int(value_lsb)))
    return with_parity(((v & 0x3FFF) << 2) | (S_OK_BIT if s_ok else 0))


def sample_flags(status: int, rate_word: int) -> int:
    """A rate sample's flags from the frame's two words: a broken parity on either word sets
    ``FLAG_PARITY``, S_OK low in the rate word ``FLAG_STATUS``, LOOPF_OK low in the status word
    ``FLAG_LOOP`` (:mod:`gyrocompass.core.records.samples`)."""
    _v, s_ok, par = decode_rate_word(rate_word)
    flags = 0
    if not par or not parity_ok(status):
        flags |= FLAG_PARITY
    if not s_ok:
        flags |= FLAG_STATUS
    if not status & LOOPF_OK_BIT:
        flags |= FLAG_LOOP
    return flags


def decode_status_word(word: int) -> tuple[bool, bool, bool]:
    """(S_OK, LOOPF_OK, parity ok) of a STATUS data word."""
    return bool(word & S_OK_BIT), bool(word & LOOPF_OK_BIT), parity_ok(word)


def temperature_c(word: int, *, offset_lsb: float = TEMP_OFFSET_LSB, lsb_per_c: float = TEMP_LSB_PER_C) -> float:
    """The TEMP data word in degC by ``(raw14 + offset) / scale`` (see the module notes)."""
    raw = word & 0xFFFF
    value = (raw - 0x10000 if raw & 0x8000 else raw) >> 2
    return (value + offset_lsb) / lsb_per_c


def encode_temperature_word(temp_c: float, *, offset_lsb: float = TEMP_OFFSET_LSB, lsb_per_c: float = TEMP_LSB_PER_C) -> int:
    """The TEMP data word for a temperature (the inverse of :func:`temperature_c`)."""
    v = max(-8192, min(8191, round(temp_c * lsb_per_c - offset_lsb)))
    return with_parity((v & 0x3FFF) << 2)


def accel_frame(address: int, *, write_data: int | None = None) -> bytes:
    """The 2 bytes of an accelerometer frame: address byte, then 0 (read) or the data byte."""
    if not 0 <= address < 64:
        raise ValueError(f"accelerometer address {address:#x} is out of range")
    head = with_parity((address << 2) | (int(write_data is not None) << 1), bits=8)
    return bytes([head, 0 if write_data is None else write_data & 0xFF])


def accel_axis(lsb: int, msb: int) -> int:
    """A signed 16-bit axis value from its two registers."""
    v = (msb << 8) | lsb
    return v - 0x10000 if v & 0x8000 else v
