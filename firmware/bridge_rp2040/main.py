# gyrocompass bridge: an SCC1300-D02 sampled on a hardware timer, streamed over USB serial.
#
# MicroPython on an RP2040 board (Raspberry Pi Pico).  Wiring (SPI0, mode 0, 500 kHz):
#   GP18 SCK, GP19 MOSI, GP16 MISO; GP17 the gyro's chip select, GP20 the accelerometer's.
# Copy this file to the board as main.py (mpremote cp main.py :main.py), or its compiled form
# (mpy-cross -march=armv6m main.py gives main.mpy; a two-line main.py then imports it).  The host
# driver is gyrocompass.devices.hardware.bridge; the frame format is in
# gyrocompass/devices/hardware/bridge_protocol.py, and this file must stay in step with it
# (tests/devices/test_bridge_firmware.py runs this file under CPython against the host's decoder).
#
# How it holds 1 kHz:
# - The timer callback is a hard interrupt (Timer(..., hard=True)) that only reads the part and
#   writes small integers into preallocated arrays: no object is created there (no list, tuple,
#   bytes, float or long integer; every value stays below 2**30, MicroPython's small integers),
#   so the garbage collector never runs inside it and never delays it.
# - The ring is a fixed array written by the interrupt and read by the main loop, one index
#   each.  A full ring drops the sample, and the sequence number still advances: the host sees
#   the gap.  A tick the interrupt could not serve in time (more than half a period late) also
#   advances the sequence number by the periods missed, so a missed tick is a gap too.
# - The main loop frames what the ring holds (struct.pack_into into one preallocated frame, a
#   CRC-16 by table under the native emitter) and writes it to USB.
# - Time stamps: the RP2040's time.ticks_us() wraps at 2**30 us (17.9 min).  The interrupt stores
#   the raw tick; the main loop extends it to a 32-bit microsecond count of its own with
#   time.ticks_diff between consecutive samples, so the host unwraps at 2**32 as the identity
#   line says (t_bits=32).
# - Start-up follows Murata's TN92: wait 800 ms, read STATUS twice to clear its flags, re-read it
#   if S_OK stays low, soft-reset (IC_ID bit 1) if LOOPF_OK stays low (or the word fails its odd
#   parity, as a silent bus's 0xFFFF does), at most twice; the
#   identity line reports the outcome (startup=ok|failed, the STATUS word, the resets), and so
#   does the status line the host can ask for at any time (S).
#
# Commands (one byte each): I identify, S status, G start streaming, H halt.

import struct
import sys

try:  # on the board
    import machine
    import micropython
    import select
    import time

    ON_BOARD = True
    native = micropython.native
except ImportError:  # on a PC, for the tests: the logic runs with stand-ins for the part and the clock
    ON_BOARD = False

    def native(f):
        return f

from array import array

RATE_HZ = 1000
PERIOD_US = 1000000 // RATE_HZ
TEMP_EVERY = 500      # 2 Hz
ACCEL_EVERY = 100     # 10 Hz
RING = 512            # samples the main loop may fall behind by (0.5 s at 1 kHz)
MAGIC = b"\xa5\x5a"
# the same bytes as the host's "<2sHIHHHB3h": the accelerometer's words are sent as they came
BODY = "<2sHIHHHB3H"
FRAME_SIZE = 23
RATE_X, IC_ID, STATUS, TEMP = 0x00, 0x07, 0x08, 0x0A
S_OK, LOOPF_OK, SOFT_RESET = 1 << 1, 1 << 2, 1 << 1
ACC_X_LSB, ACC_INT_STATUS, ACC_CTRL = 0x04, 0x16, 0x01

# the state array's slots (the interrupt's only mutable state besides the ring)
SEQ = 0         # the last sample's sequence number
LAST = 1        # the tick the last sample was due at
HEAD = 2        # the ring's next free slot (written by the interrupt only)
TAIL = 3        # the ring's oldest sample (written by the main loop only)
DROPPED = 4     # samples lost to a full ring
MISSED = 5      # timer ticks not served in time
TEMP_LEFT = 6   # samples until the next temperature reading
ACCEL_LEFT = 7  # samples until the next accelerometer reading
TEMP_WORD = 8   # the latest TEMP data word
ACC0 = 9        # three slots: the latest accelerometer words


def _crc_table():
    tab = array("H", [0] * 256)
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        tab[i] = crc
    return tab


CRC_TABLE = _crc_table()


@native
def crc16(buf, n=-1):
    # CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection) of the first n bytes, by table
    if n < 0:
        n = len(buf)
    tab = CRC_TABLE
    crc = 0xFFFF
    i = 0
    while i < n:
        crc = ((crc << 8) & 0xFF00) ^ tab[((crc >> 8) ^ buf[i]) & 0xFF]
        i += 1
    return crc


def odd(word, bits=16):
    w = word & ((1 << bits) - 1) & ~1
    ones = 0
    v = w
    while v:
        ones += v & 1
        v >>= 1
    return w | (0 if ones % 2 else 1)


def parity_ok(word, bits=16):
    ones = 0
    v = word & ((1 << bits) - 1)
    while v:
        ones += v & 1
        v >>= 1
    return ones % 2 == 1


def gyro_frame(address, write_data=-1):
    cmd = odd((address << 3) | (4 if write_data >= 0 else 0))
    second = 0x0001 if write_data < 0 else odd((write_data & 0x7FFF) << 1)
    return bytes([cmd >> 8, cmd & 0xFF, second >> 8, second & 0xFF])


def accel_frame(address, write_data=-1):
    return bytes([odd((address << 2) | (2 if write_data >= 0 else 0), 8), write_data & 0xFF if write_data >= 0 else 0])


def encode(seq, t_us, status, rate, temp, fresh, ax, ay, az):
    frame = bytearray(FRAME_SIZE)
    struct.pack_into(BODY, frame, 0, MAGIC, seq & 0xFFFF, t_us & 0xFFFFFFFF, status, rate, temp, fresh,
                     ax & 0xFFFF, ay & 0xFFFF, az & 0xFFFF)
    c = crc16(frame, FRAME_SIZE - 2)
    frame[FRAME_SIZE - 2] = c & 0xFF
    frame[FRAME_SIZE - 1] = c >> 8
    return bytes(frame)


class Sampler:
    # The part on its SPI bus and the ring between the timer interrupt and the main loop.
    # spi: write_readinto(out, into); cs_gyro, cs_acc: value(0|1); ticks: ticks_us, ticks_diff,
    # ticks_add and sleep_ms (the time module on the board).

    def __init__(self, spi, cs_gyro, cs_acc, ticks):
        self.spi, self.cs_gyro, self.cs_acc, self.ticks = spi, cs_gyro, cs_acc, ticks
        self.st = array("i", [0] * 12)
        # the ring: one array per field, preallocated
        self.r_seq = array("H", [0] * RING)
        self.r_tick = array("i", [0] * RING)
        self.r_status = array("H", [0] * RING)
        self.r_rate = array("H", [0] * RING)
        self.r_temp = array("H", [0] * RING)
        self.r_fresh = array("B", [0] * RING)
        self.r_acc = array("H", [0] * (3 * RING))
        # the frames the interrupt sends, and what it reads back, made once
        self.cmd_rate = gyro_frame(RATE_X)
        self.cmd_temp = gyro_frame(TEMP)
        self.cmd_acc = tuple(accel_frame(ACC_X_LSB + i) for i in range(6))
        self.rx4 = bytearray(4)
        self.rx2 = bytearray(2)
        self.frame = bytearray(FRAME_SIZE)
        self.t32 = 0
        self.last_tick = 0
        self.started = False
        self.startup = "not run"
        self.status_word = 0
        self.resets = 0
        self.frames_sent = 0

    # -- the part (outside the interrupt)
    def _read(self, address):
        self.cs_gyro.value(0)
        self.spi.write_readinto(gyro_frame(address), self.rx4)
        self.cs_gyro.value(1)
        return (self.rx4[2] << 8) | self.rx4[3]

    def start_up(self):
        # TN92's sequence (see the notes at the top); the outcome is kept for the identity line
        sleep_ms = self.ticks.sleep_ms
        sleep_ms(800)
        ok = False
        status = 0
        for attempt in range(3):
            self._read(STATUS)
            status = self._read(STATUS)
            if not status & S_OK:
                status = self._read(STATUS)
            # MISO stuck high reads 0xFFFF, whose even parity tells it from a real STATUS word
            if status & S_OK and status & LOOPF_OK and parity_ok(status):
                ok = True
                break
            if attempt < 2:
                self.cs_gyro.value(0)
                self.spi.write_readinto(gyro_frame(IC_ID, SOFT_RESET), self.rx4)
                self.cs_gyro.value(1)
                self.resets += 1
                sleep_ms(800)
        self.cs_acc.value(0)
        self.spi.write_readinto(accel_frame(ACC_INT_STATUS), self.rx2)
        self.cs_acc.value(1)
        self.cs_acc.value(0)
        self.spi.write_readinto(accel_frame(ACC_CTRL, 0), self.rx2)
        self.cs_acc.value(1)
        sleep_ms(10)
        self.status_word = status
        self.startup = "ok" if ok else "failed"
        return ok

    def identity(self):
        return ("gyrocompass-bridge 2 scc1300-d02 rate_hz=%d temperature_rate_hz=2 t_bits=32 startup=%s "
                "status_word=0x%04x resets=%d\n" % (RATE_HZ, self.startup, self.status_word, self.resets))

    def status_line(self):
        st = self.st
        return ("gyrocompass-bridge-status startup=%s status_word=0x%04x resets=%d frames=%d dropped=%d missed_ticks=%d\n"
                % (self.startup, self.status_word, self.resets, self.frames_sent, st[DROPPED], st[MISSED]))

    def start(self):
        # the first interrupt, a period from now, is sample 0
        st = self.st
        now = self.ticks.ticks_us()
        st[SEQ] = -1
        st[LAST] = self.ticks.ticks_add(now, 0)
        st[HEAD] = st[TAIL] = 0
        st[TEMP_LEFT] = 1  # sample 0 reads both
        st[ACCEL_LEFT] = 1
        self.t32 = 0
        self.started = False
        self.frames_sent = 0

    # -- the interrupt: reads the part and fills the ring, allocating nothing
    def irq(self, _timer):
        st = self.st
        ticks = self.ticks
        now = ticks.ticks_us()
        n = (ticks.ticks_diff(now, st[LAST]) + (PERIOD_US >> 1)) // PERIOD_US
        if n < 1:
            n = 1
        st[LAST] = ticks.ticks_add(st[LAST], n * PERIOD_US)
        st[MISSED] += n - 1
        seq = (st[SEQ] + n) & 0xFFFF
        st[SEQ] = seq
        rx = self.rx4
        self.cs_gyro.value(0)
        self.spi.write_readinto(self.cmd_rate, rx)
        self.cs_gyro.value(1)
        status = (rx[0] << 8) | rx[1]
        rate = (rx[2] << 8) | rx[3]
        fresh = 0
        st[TEMP_LEFT] -= n
        if st[TEMP_LEFT] <= 0:
            st[TEMP_LEFT] += TEMP_EVERY
            self.cs_gyro.value(0)
            self.spi.write_readinto(self.cmd_temp, rx)
            self.cs_gyro.value(1)
            st[TEMP_WORD] = (rx[2] << 8) | rx[3]
            fresh |= 1
        st[ACCEL_LEFT] -= n
        if st[ACCEL_LEFT] <= 0:
            st[ACCEL_LEFT] += ACCEL_EVERY
            rx2 = self.rx2
            cmd = self.cmd_acc
            i = 0
            while i < 3:
                self.cs_acc.value(0)
                self.spi.write_readinto(cmd[2 * i], rx2)
                self.cs_acc.value(1)
                lsb = rx2[1]
                self.cs_acc.value(0)
                self.spi.write_readinto(cmd[2 * i + 1], rx2)
                self.cs_acc.value(1)
                st[ACC0 + i] = lsb | (rx2[1] << 8)
                i += 1
            fresh |= 2
        head = st[HEAD]
        nxt = head + 1
        if nxt == RING:
            nxt = 0
        if nxt == st[TAIL]:  # the main loop fell behind: drop, the sequence number shows it
            st[DROPPED] += 1
            return
        self.r_seq[head] = seq
        self.r_tick[head] = now
        self.r_status[head] = status
        self.r_rate[head] = rate
        self.r_temp[head] = st[TEMP_WORD]
        self.r_fresh[head] = fresh
        j = 3 * head
        self.r_acc[j] = st[ACC0]
        self.r_acc[j + 1] = st[ACC0 + 1]
        self.r_acc[j + 2] = st[ACC0 + 2]
        st[HEAD] = nxt

    # -- the main loop: frames what the ring holds
    def pending(self):
        return self.st[HEAD] != self.st[TAIL]

    def next_frame(self):
        # the oldest sample as a frame (a preallocated bytearray, valid until the next call)
        st = self.st
        i = st[TAIL]
        tick = self.r_tick[i]
        if self.started:
            self.t32 = (self.t32 + self.ticks.ticks_diff(tick, self.last_tick)) & 0xFFFFFFFF
        else:
            self.started = True
        self.last_tick = tick
        j = 3 * i
        frame = self.frame
        struct.pack_into(BODY, frame, 0, MAGIC, self.r_seq[i], self.t32, self.r_status[i], self.r_rate[i],
                         self.r_temp[i], self.r_fresh[i], self.r_acc[j], self.r_acc[j + 1], self.r_acc[j + 2])
        c = crc16(frame, FRAME_SIZE - 2)
        frame[FRAME_SIZE - 2] = c & 0xFF
        frame[FRAME_SIZE - 1] = c >> 8
        nxt = i + 1
        st[TAIL] = 0 if nxt == RING else nxt
        self.frames_sent += 1
        return frame


def main():
    micropython.alloc_emergency_exception_buf(100)
    spi = machine.SPI(0, baudrate=500_000, polarity=0, phase=0, sck=machine.Pin(18), mosi=machine.Pin(19),
                      miso=machine.Pin(16))
    cs_gyro = machine.Pin(17, machine.Pin.OUT, value=1)
    cs_acc = machine.Pin(20, machine.Pin.OUT, value=1)
    sampler = Sampler(spi, cs_gyro, cs_acc, time)
    sampler.start_up()
    timer = machine.Timer(-1)  # the rp2 port's timer (id -1), hard at init
    poll = select.poll()
    poll.register(sys.stdin, select.POLLIN)
    out = sys.stdout.buffer
    cmd_in = sys.stdin.buffer
    callback = sampler.irq  # one bound method, made here, not at every tick
    running = False
    while True:
        if poll.poll(0):
            c = cmd_in.read(1)
            if c == b"I":
                out.write(sampler.identity().encode())
            elif c == b"S":
                out.write(sampler.status_line().encode())
            elif c == b"G" and not running:
                sampler.start()
                running = True
                timer.init(freq=RATE_HZ, mode=machine.Timer.PERIODIC, callback=callback, hard=True)
            elif c == b"H":
                timer.deinit()
                running = False
        while sampler.pending():
            out.write(sampler.next_frame())


if ON_BOARD:
    main()
