# gyrocompass bridge: an SCC1300-D02 sampled on a hardware timer, streamed over USB serial.
#
# MicroPython on an RP2040 board (Raspberry Pi Pico).  Wiring (SPI0, mode 0, 500 kHz):
#   GP18 SCK, GP19 MOSI, GP16 MISO; GP17 the gyro's chip select, GP20 the accelerometer's.
# Copy this file to the board as main.py (mpremote cp main.py :main.py).  The host driver is
# gyrocompass.devices.hardware.bridge; the frame format is in
# gyrocompass/devices/hardware/bridge_protocol.py, and this file must stay in step with it
# (tests/devices/test_bridge.py runs this file's encoder against the host's decoder).
#
# Commands (one byte each): I identify, G start streaming, H halt.

import struct
import sys

try:  # on the board
    import machine
    import micropython
    import select
    import time
    ON_BOARD = True
except ImportError:  # on a PC, for the tests of the encoder
    ON_BOARD = False

RATE_HZ = 1000
TEMP_EVERY = 500      # 2 Hz
ACCEL_EVERY = 100     # 10 Hz
MAGIC = b"\xa5\x5a"
BODY = "<2sHIHHHB3h"
RATE_X, TEMP, STATUS = 0x00, 0x0A, 0x08
ACC_X_LSB, ACC_INT_STATUS, ACC_CTRL = 0x04, 0x16, 0x01


def crc16(data):
    # CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def odd(word, bits=16):
    w = word & ((1 << bits) - 1) & ~1
    ones = 0
    v = w
    while v:
        ones += v & 1
        v >>= 1
    return w | (0 if ones % 2 else 1)


def gyro_frame(address):
    cmd = odd(address << 3)
    return bytes([cmd >> 8, cmd & 0xFF, 0x00, 0x01])


def accel_frame(address):
    return bytes([odd(address << 2, 8), 0])


def encode(seq, t_us, status, rate, temp, fresh, ax, ay, az):
    body = struct.pack(BODY, MAGIC, seq & 0xFFFF, t_us & 0xFFFFFFFF, status, rate, temp, fresh, ax, ay, az)
    c = crc16(body)
    return body + bytes([c & 0xFF, c >> 8])


if ON_BOARD:
    spi = machine.SPI(0, baudrate=500_000, polarity=0, phase=0, sck=machine.Pin(18), mosi=machine.Pin(19),
                      miso=machine.Pin(16))
    cs_gyro = machine.Pin(17, machine.Pin.OUT, value=1)
    cs_acc = machine.Pin(20, machine.Pin.OUT, value=1)
    tx = bytearray(4)
    rx = bytearray(4)
    rx2 = bytearray(2)

    def xfer(cs, out, into):
        cs.value(0)
        spi.write_readinto(out, into)
        cs.value(1)

    state = {"seq": 0, "temp": 1, "acc": (0, 0, 0), "run": False}
    ring = []

    def sample(_timer):
        k = state["seq"]
        xfer(cs_gyro, gyro_frame(RATE_X), rx)
        status = (rx[0] << 8) | rx[1]
        rate = (rx[2] << 8) | rx[3]
        t_us = time.ticks_us()
        fresh = 0
        if k % TEMP_EVERY == 0:
            xfer(cs_gyro, gyro_frame(TEMP), rx)
            state["temp"] = (rx[2] << 8) | rx[3]
            fresh |= 1
        if k % ACCEL_EVERY == 0:
            regs = []
            for i in range(6):
                xfer(cs_acc, accel_frame(ACC_X_LSB + i), rx2)
                regs.append(rx2[1])
            acc = []
            for i in range(3):
                v = regs[2 * i] | (regs[2 * i + 1] << 8)
                acc.append(v - 0x10000 if v & 0x8000 else v)
            state["acc"] = tuple(acc)
            fresh |= 2
        if len(ring) < 256:  # the USB side fell behind: the frame is dropped and seq shows it
            ring.append((k, t_us, status, rate, state["temp"], fresh) + state["acc"])
        state["seq"] = k + 1

    def start_up():
        time.sleep_ms(800)
        for _ in range(2):
            xfer(cs_gyro, gyro_frame(STATUS), rx)
        xfer(cs_acc, accel_frame(ACC_INT_STATUS), rx2)
        cs_acc.value(0)
        spi.write(bytes([odd((ACC_CTRL << 2) | 2, 8), 0]))
        cs_acc.value(1)
        time.sleep_ms(10)

    start_up()
    timer = machine.Timer()
    poll = select.poll()
    poll.register(sys.stdin, select.POLLIN)
    out = sys.stdout.buffer
    while True:
        if poll.poll(0):
            c = sys.stdin.buffer.read(1)
            if c == b"I":
                out.write(b"gyrocompass-bridge 1 scc1300-d02 rate_hz=%d temperature_rate_hz=2\n" % RATE_HZ)
            elif c == b"G" and not state["run"]:
                state["seq"] = 0
                state["run"] = True
                timer.init(freq=RATE_HZ, mode=machine.Timer.PERIODIC, callback=sample)
            elif c == b"H":
                timer.deinit()
                state["run"] = False
                ring.clear()
        while ring:
            irq = machine.disable_irq()
            item = ring.pop(0)
            machine.enable_irq(irq)
            out.write(encode(*item))
