"""The bridge firmware (``firmware/bridge_rp2040/main.py``): it compiles for the RP2040, it
type-checks against the RP2 MicroPython stubs, its timer interrupt allocates nothing, and its
stream, run under CPython against the emulated SCC1300-D02 on a clock that wraps at 2**30 as the
RP2040's ``time.ticks_us()`` does, decodes on the host over a simulated 8-h run without a false
gap.  Nothing here ran on a board: the README says what was and was not measured there."""

from __future__ import annotations

import ast
import importlib.util
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

from gyrocompass.devices.emulators.scc1300 import SCC1300Emulator
from gyrocompass.devices.hardware import bridge_protocol as bp
from gyrocompass.devices.hardware import scc1300_protocol as sp

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware" / "bridge_rp2040" / "main.py"
STUBS = Path(sys.prefix) / "micropython-stubs"  # make installs them there (requirements-firmware.lock)

TICKS_PERIOD = 1 << 30  # the RP2040 port's ticks_us() period (MicroPython's TICKS_PERIOD there)


def _firmware():
    spec = importlib.util.spec_from_file_location("bridge_firmware", FIRMWARE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # off the board: defines the logic, runs nothing
    return mod


class Ticks:
    """MicroPython's ticks functions on a clock the test moves: ``ticks_us`` wraps at 2**30,
    ``ticks_diff`` and ``ticks_add`` work modulo the period (the semantics of the time module)."""

    def __init__(self, start_us: int = 0) -> None:
        self.now_us = start_us

    def ticks_us(self):
        return self.now_us % TICKS_PERIOD

    def ticks_add(self, t, delta):
        return (t + delta) % TICKS_PERIOD

    def ticks_diff(self, a, b):
        half = TICKS_PERIOD // 2
        return ((a - b + half) % TICKS_PERIOD) - half

    def sleep_ms(self, ms):
        self.now_us += int(ms) * 1000


class Pin:
    def __init__(self) -> None:
        self.level = 1

    def value(self, v):
        self.level = v


class Spi:
    """The bus: the frame goes to the part whose chip select is low."""

    def __init__(self, part, cs_gyro, cs_acc) -> None:
        self.part, self.cs_gyro, self.cs_acc = part, cs_gyro, cs_acc

    def write_readinto(self, out, into):
        if self.cs_gyro.level == 0:
            into[:] = self.part.exchange(bytes(out))
        elif self.cs_acc.level == 0:
            into[:] = self.part.exchange_accel(bytes(out))
        else:
            raise AssertionError("SPI transfer with no chip select low")


def _sampler(fw, *, start_us=0, part=None):
    part = part or SCC1300Emulator(rate_deg_s=lambda t: 0.5, temperature_c=lambda t: 30.0, powered_at_s=0.0,
                                   startup_s=0.0)
    cs_g, cs_a = Pin(), Pin()
    ticks = Ticks(start_us)
    s = fw.Sampler(Spi(part, cs_g, cs_a), cs_g, cs_a, ticks)
    return s, ticks, part


def test_compiles_for_the_rp2040_with_mpy_cross(tmp_path):
    out = tmp_path / "main.mpy"
    r = subprocess.run([sys.executable, "-m", "mpy_cross", "-march=armv6m", "-o", str(out), str(FIRMWARE)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    head = out.read_bytes()[:4]
    assert head[0] == ord("M") and head[1] == 6  # an .mpy of format 6 (MicroPython 1.22 and later)


def test_type_checks_against_the_rp2_micropython_stubs():
    assert (STUBS / "machine.pyi").is_file() and (STUBS / "stdlib" / "VERSIONS").is_file(), \
        f"the RP2 stubs are missing from {STUBS}: make installs them (requirements-firmware.lock)"
    env = {**os.environ, "MYPYPATH": str(STUBS)}
    r = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "firmware" / "mypy.ini"),
                        "--custom-typeshed-dir", str(STUBS), "--cache-dir", os.devnull, str(FIRMWARE)],
                       capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert r.returncode == 0 and "Success" in r.stdout, r.stdout + r.stderr


def test_the_type_check_catches_a_wrong_call(tmp_path):
    """The check has teeth: the same file with a call the RP2 API does not have fails it."""
    bad = tmp_path / "main.py"
    bad.write_text(FIRMWARE.read_text().replace("timer = machine.Timer(-1)", "timer = machine.Timer()"))
    env = {**os.environ, "MYPYPATH": str(STUBS)}
    r = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "firmware" / "mypy.ini"),
                        "--custom-typeshed-dir", str(STUBS), "--cache-dir", os.devnull, str(bad)],
                       capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert r.returncode == 1 and "Timer" in r.stdout, r.stdout


# what MicroPython may do in a hard interrupt without touching the heap: call these methods,
# index preallocated arrays and buffers, and do small-integer arithmetic
IRQ_CALLS = {"value", "write_readinto", "ticks_us", "ticks_diff", "ticks_add"}


def _allocating_constructs(func: ast.FunctionDef) -> list[str]:
    found = []
    for node in ast.walk(func):
        kind = type(node).__name__
        if isinstance(node, (ast.List, ast.Tuple, ast.Dict, ast.Set, ast.ListComp, ast.DictComp, ast.SetComp,
                             ast.GeneratorExp, ast.JoinedStr, ast.Lambda, ast.Slice, ast.Try, ast.Raise,
                             ast.FunctionDef, ast.Yield, ast.Await, ast.Starred)):
            if isinstance(node, ast.Tuple) and isinstance(getattr(node, "ctx", None), ast.Store):
                found.append(f"tuple unpacking at line {node.lineno}")
            elif node is not func:
                found.append(f"{kind} at line {node.lineno}")
        elif isinstance(node, ast.Constant) and not isinstance(node.value, int | type(None)):
            found.append(f"a {type(node.value).__name__} constant at line {node.lineno}")
        elif isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Div, ast.Pow, ast.MatMult)):
            found.append(f"{type(node.op).__name__} (a float or a long) at line {node.lineno}")
        elif isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "?")
            if name not in IRQ_CALLS or node.keywords:
                found.append(f"a call of {name} at line {node.lineno}")
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            found.append(f"an attribute store ({node.attr}) at line {node.lineno}")
        elif isinstance(node, ast.For):
            found.append(f"a for loop at line {node.lineno}")
    return found


def _irq_source(path: Path, name: str) -> ast.FunctionDef:
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name == name:
            return node
    raise AssertionError(f"no function {name} in {path}")


def test_the_interrupt_uses_only_what_allocates_nothing_in_micropython():
    """MicroPython's rules for a hard interrupt, read off the code: no container, string, float,
    slice, keyword call, exception or closure, no call but the part's and the clock's."""
    assert _allocating_constructs(_irq_source(FIRMWARE, "irq")) == []


def test_the_rules_catch_the_old_firmwares_callback(tmp_path):
    """The callback of the firmware this replaced built a list and tuples and popped a list in
    every tick; the same rules find them."""
    old = tmp_path / "old.py"
    old.write_text(
        "def sample(_timer):\n"
        "    k = state['seq']\n"
        "    xfer(cs_gyro, gyro_frame(RATE_X), rx)\n"
        "    regs = []\n"
        "    for i in range(6):\n"
        "        regs.append(rx2[1])\n"
        "    ring.append((k, t_us, status, rate, state['temp'], fresh) + state['acc'])\n")
    found = _allocating_constructs(_irq_source(old, "sample"))
    assert any("List" in f for f in found) and any("Tuple" in f for f in found) and any("append" in f for f in found)


def test_the_interrupt_retains_no_memory_over_many_ticks():
    """tracemalloc under CPython: after a warm-up, 20 000 ticks (temperature and accelerometer
    reads among them) leave no block allocated by the firmware (the old callback's ring of tuples
    grew by one a tick)."""
    fw = _firmware()
    s, ticks, _ = _sampler(fw)
    s.start_up()
    s.start()

    def tick(n):
        for _ in range(n):
            ticks.now_us += fw.PERIOD_US
            s.irq(None)
            if not s.pending():
                continue
            s.st[fw.TAIL] = s.st[fw.HEAD]  # the main loop's work, skipped: only the interrupt is measured

    tick(2000)
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot().filter_traces([tracemalloc.Filter(True, str(FIRMWARE))])
        tick(20000)
        after = tracemalloc.take_snapshot().filter_traces([tracemalloc.Filter(True, str(FIRMWARE))])
    finally:
        tracemalloc.stop()
    grown = [d for d in after.compare_to(before, "lineno") if d.size_diff > 0]
    assert grown == [], grown


def _run(fw, s, ticks, seconds, *, late_every=0, stall_at=None):
    """Tick the sampler at its rate for ``seconds`` and frame what it rings, as the main loop does."""
    out = bytearray()
    n = int(seconds * fw.RATE_HZ)
    for k in range(n):
        ticks.now_us += fw.PERIOD_US
        if stall_at is not None and k == stall_at:
            ticks.now_us += 3 * fw.PERIOD_US  # interrupts held off for three periods
        s.irq(None)
        while s.pending():
            out += s.next_frame()
    return bytes(out)


def test_start_up_follows_tn92_and_reports_it():
    fw = _firmware()
    part = SCC1300Emulator(powered_at_s=0.0, startup_s=0.0)
    part.loop_unlocked = True  # the drive loop will not lock until a soft reset
    s, _ticks, _ = _sampler(fw, part=part)
    assert s.start_up() is True and s.resets == 1 and part.resets == 1
    ident = bp.parse_identity(s.identity())
    assert ident["startup"] == "ok" and ident["t_bits"] == "32" and ident["resets"] == "1"
    part.dead = True  # MISO stuck high: S_OK and LOOPF_OK never come
    s2, _t, _ = _sampler(fw, part=part)
    assert s2.start_up() is False and s2.resets == 2
    assert "startup=failed" in s2.identity() and "startup=failed" in s2.status_line()


def test_frames_decode_on_the_host_with_the_parts_values():
    fw = _firmware()
    s, ticks, _ = _sampler(fw)
    s.start_up()
    s.start()
    frames = bp.FrameDecoder().feed(_run(fw, s, ticks, 1.0))
    assert len(frames) == 1000 and [f.seq for f in frames] == list(range(1000))
    assert all(sp.decode_rate_word(f.rate)[0] == 25 for f in frames)  # 0.5 deg/s at 50 LSB per deg/s
    assert sum(f.fresh & bp.FRESH_TEMP for f in frames) == 2 and sum(bool(f.fresh & bp.FRESH_ACCEL) for f in frames) == 10
    assert frames[-1].accel[2] == 1800  # 1 g on z at 1800 LSB per g
    dt = {frames[i + 1].t_us - frames[i].t_us for i in range(999)}
    assert dt == {1000}


def test_a_missed_tick_and_a_full_ring_are_gaps_in_the_sequence():
    fw = _firmware()
    s, ticks, _ = _sampler(fw)
    s.start_up()
    s.start()
    frames = bp.FrameDecoder().feed(_run(fw, s, ticks, 0.1, stall_at=50))
    seqs = [f.seq for f in frames]
    assert seqs[:50] == list(range(50)) and seqs[50:52] == [53, 54]  # three ticks missed: a gap of three
    assert s.st[fw.MISSED] == 3
    # the main loop stops framing: the ring fills, the interrupt drops, the sequence goes on
    for _ in range(fw.RING + 10):
        ticks.now_us += fw.PERIOD_US
        s.irq(None)
    assert s.st[fw.DROPPED] == 11
    got = bp.FrameDecoder().feed(b"".join(bytes(s.next_frame()) for _ in range(fw.RING - 1)))
    ticks.now_us += fw.PERIOD_US
    s.irq(None)
    late = bp.FrameDecoder().feed(bytes(s.next_frame()))
    tracker = bp.SequenceTracker()
    lost = [tracker.next(f.seq) for f in got + late]
    assert lost[-1] == 11 and sum(lost) == 11


@pytest.mark.parametrize("start_us", [TICKS_PERIOD - 3_000_000, 0])
def test_an_eight_hour_stream_unwraps_without_a_false_gap(start_us):
    """Eight hours at 1 kHz: the board's ticks wrap at 2**30 us 26 times, the firmware's 32-bit
    count at 2**32 six times, the sequence at 65536 439 times.  The first and the last two
    minutes are whole frames (the firmware's interrupt and main loop, the host's decoder: a 2**30
    wrap of the ticks falls in the first three seconds of one case, a sequence wrap in each
    window); in between, 97 samples a step, the firmware's extension of the ticks it rings
    (its main loop's arithmetic, taken from its own state) goes to the host's unwrapper, which
    needs a stamp only every half period.  Every interval is what the clock did: no false gap."""
    fw = _firmware()
    s, ticks, _ = _sampler(fw, start_us=start_us)
    s.start_up()
    s.start()
    host = bp.TickUnwrapper(32)
    seq = bp.SequenceTracker()
    period = fw.PERIOD_US
    total = 8 * 3600 * fw.RATE_HZ
    window = 120 * fw.RATE_HZ
    times = []

    def take(frames):
        for f in frames:
            assert seq.next(f.seq) == 0, f.seq
            times.append(host.seconds(f.t_us))

    take(bp.FrameDecoder().feed(_run(fw, s, ticks, window / fw.RATE_HZ)))
    assert len(times) == window and all(abs(b - a - 1e-3) < 1e-9 for a, b in zip(times, times[1:]))
    t_window_end = times[-1]
    # the middle, 97 samples a step
    step = 97
    done = window
    raw, last_tick, t32, k = ticks.now_us, s.last_tick, s.t32, s.st[fw.SEQ]
    middle = []
    wraps32 = 0
    while done + step <= total - window:
        raw += step * period
        tick = raw % TICKS_PERIOD
        t_new = (t32 + ticks.ticks_diff(tick, last_tick)) & 0xFFFFFFFF
        wraps32 += t_new < t32
        t32, last_tick = t_new, tick
        k = (k + step) & 0xFFFF
        done += step
        middle.append(host.seconds(t32))
    assert wraps32 == 6
    gaps = [b - a for a, b in zip([t_window_end] + middle, middle)]
    assert max(gaps) - min(gaps) < 1e-6 and abs(gaps[0] - step * 1e-3) < 1e-6
    # the last window: the sampler continues from where the middle left its state
    s.last_tick, s.t32 = last_tick, t32
    s.st[fw.SEQ], s.st[fw.LAST] = k, raw % TICKS_PERIOD
    seq._last = k  # the frames of the middle were consecutive
    ticks.now_us = raw
    times.clear()
    take(bp.FrameDecoder().feed(_run(fw, s, ticks, (total - done) / fw.RATE_HZ)))
    assert abs(times[0] - middle[-1] - 1e-3) < 1e-9
    assert all(abs(b - a - 1e-3) < 1e-9 for a, b in zip(times, times[1:]))
    assert times[-1] - (t_window_end - (window - 1) * 1e-3) == pytest.approx((total - 1) * 1e-3, abs=1e-6)


def test_the_host_unwraps_the_old_firmwares_30_bit_stamps():
    """Version 1 sent the raw 30-bit ticks; unwrapped at 2**32 (what the host did) they jumped
    back by 17.9 min at every wrap, and the clock mapping squeezed 2000 samples into a microsecond
    and then left a gap.  The identity line without t_bits means 30 bits now."""
    stamps = [(TICKS_PERIOD - 5000 + 1000 * k) % TICKS_PERIOD for k in range(10)]
    right = bp.TickUnwrapper(30)
    wrong = bp.TickUnwrapper(32)
    good = [right.seconds(t) for t in stamps]
    bad = [wrong.seconds(t) for t in stamps]
    assert all(abs(b - a - 1e-3) < 1e-9 for a, b in zip(good, good[1:]))
    assert min(b - a for a, b in zip(bad, bad[1:])) < -1000  # the old unwrapping went back in time
