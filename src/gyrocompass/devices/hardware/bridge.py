"""The host side of the microcontroller bridge: an SCC1300-D02 sampled on the bridge's hardware
timer, its frames streamed over USB serial (:mod:`.bridge_protocol` has the format; the reference
firmware is ``firmware/bridge_rp2040/main.py`` in the repository).

A thread reads the port, decodes the frames, and hands the samples to the experiment through a
:class:`~gyrocompass.devices.hardware.acquisition.SampleBuffer`.  It counts what the link did:
CRC failures, dropped frames (a jump in ``seq``: the gap shows in the time stamps too),
duplicated or out-of-order frames (skipped).  Time stamps come from the bridge's own clock (so the
samples keep the timer's even spacing, free of USB latency), placed on the host's clock by the
smallest observed delay over the last two seconds, which follows the crystals' drift (tens of ppm).
"""

from __future__ import annotations

import time
from typing import Any

from gyrocompass.devices.hardware import bridge_protocol as bp
from gyrocompass.devices.hardware import scc1300_protocol as sp
from gyrocompass.devices.hardware.acquisition import ClockMapper, HardwareClock, ThreadedGyro
from gyrocompass.devices.hardware.serial_link import Link, on_port
from gyrocompass.devices.interfaces import DeviceError

#: how long the offset between the bridge's clock and the host's is tracked back, s
OFFSET_WINDOW_S = 2.0
#: no byte for this long: the bridge is gone (a bridge sends a frame a millisecond; the margin is
#: for a host so loaded that this thread is not scheduled for seconds, whose backlog then arrives)
STALL_S = 5.0


class BridgeGyro(ThreadedGyro):
    """A :class:`~gyrocompass.devices.interfaces.Gyro` on the bridge (see the module notes).

    Parameters
    ----------
    link : Link
        The connection to the bridge (:meth:`open` opens its USB serial port, ``/dev/ttyACM0``).
    clock : HardwareClock
        The rig's clock.
    sensitivity_lsb_per_deg_s, temp_offset_lsb, temp_lsb_per_c : float
        The part's scale factors (:class:`~gyrocompass.devices.hardware.scc1300.SCC1300`).
    range_deg_s : float
        Samples at the range are flagged saturated.
    """

    @classmethod
    def open(cls, port: str, clock: HardwareClock, *, baud: int = 115200, timeout_s: float = 2.0,
             **options: Any) -> BridgeGyro:
        """The bridge on a serial port (``baud`` matters to UART bridges only; USB CDC ignores it),
        every answer awaited at most ``timeout_s``; ``options`` as the class takes them."""
        return on_port(lambda link: cls(link, clock, **options), port, baud, what="gyro bridge", timeout_s=timeout_s)

    def __init__(self, link: Link, clock: HardwareClock, *,
                 sensitivity_lsb_per_deg_s: float = sp.D02_LSB_PER_DEG_S, temp_offset_lsb: float = sp.TEMP_OFFSET_LSB,
                 temp_lsb_per_c: float = sp.TEMP_LSB_PER_C, temp_confirmed: bool = False,
                 range_deg_s: float = sp.D02_RANGE_DEG_S) -> None:
        port = link.port
        self.port, self.clock = port, clock
        self.lsb_per_deg_s, self.temp_offset_lsb, self.temp_lsb_per_c = sensitivity_lsb_per_deg_s, temp_offset_lsb, temp_lsb_per_c
        self.temp_confirmed = temp_confirmed
        self._link = link
        try:
            self._link.write(bp.HALT)
            self._drain()
            self._link.write(bp.IDENTIFY)
            line = self._identity_line()
            if not line.startswith(bp.IDENT_PREFIX):
                raise DeviceError(f"gyro bridge on {port}: answered {line[:60]!r} to I, not '{bp.IDENT_PREFIX} ...' "
                                  "(is the bridge firmware flashed?)")
            self.identity = line
            fields = bp.parse_identity(line)
            rate_hz = float(fields.get("rate_hz", "1000"))
            t_bits = int(fields.get("t_bits", "30"))  # version 1 sent the RP2040's raw 30-bit ticks
            if fields.get("startup", "ok") != "ok":
                raise DeviceError(f"gyro bridge on {port}: the gyro's start-up failed (STATUS word "
                                  f"{fields.get('status_word', '?')} after {fields.get('resets', '?')} soft resets: S_OK or "
                                  "LOOPF_OK stays low); check the part's supply and wiring, then power-cycle the bridge")
            self._link.discard_input()
            self._link.write(bp.GO)
        except (DeviceError, ValueError) as exc:
            self._link.close()
            if isinstance(exc, DeviceError):
                raise
            raise DeviceError(f"gyro bridge on {port}: malformed identity line {line[:80]!r}") from None
        self.decoder = bp.FrameDecoder()
        self.latest_accel_g: tuple[float, float, float] | None = None
        self._clock_map = ClockMapper(OFFSET_WINDOW_S)
        self._seq = bp.SequenceTracker()
        self._ticks = bp.TickUnwrapper(t_bits)
        self.has_accelerometer = True  # the firmware reads the part's accelerometer at 10 Hz
        self._start_acquisition(rate_hz, range_deg_s, "bridge acquisition", read_clock=clock)

    def _drain(self, quiet_s: float = 0.1) -> None:
        """Drop what a bridge left streaming (a host killed mid-run never said HALT) sends until it
        has been quiet for ``quiet_s``: the frames already in the USB and pty buffers keep
        arriving after the HALT."""
        deadline = self._link.now_s() + self._link.timeout_s
        while self._link.read_some(quiet_s):
            if self._link.now_s() > deadline:
                raise DeviceError(f"gyro bridge on {self.port}: still streaming {self._link.timeout_s:g} s after HALT "
                                  "(is the bridge firmware flashed?)")

    def _identity_line(self) -> str:
        """The reply to I: the line that starts with the identity prefix (a frame that slipped in
        before it, or ends in it, is not the reply)."""
        deadline = self._link.now_s() + self._link.timeout_s
        while True:
            line = self._link.read_until(b"\n", asked="I (identify)").decode(errors="replace")
            at = line.find(bp.IDENT_PREFIX)
            if at >= 0:
                return line[at:].strip()
            if self._link.now_s() > deadline:
                return line.strip()  # said as it is: not the bridge's identity

    def _loop(self) -> None:
        last_frame = time.monotonic()
        try:
            while not self._stop.is_set():
                data = self._link.read_some(0.05)
                # the map works on the monotonic clock, and each stamp goes onto the rig's clock as
                # it is handed over: a resumed run's clock jump (load_state_dict) then moves every
                # later stamp with it, where a map on the rig's clock would slew into it at 0.5 % a second
                rx = time.monotonic()
                if not data:
                    if time.monotonic() - last_frame > STALL_S:
                        raise DeviceError(f"gyro bridge on {self.port}: no frame for {STALL_S:g} s (bridge reset or unplugged?)")
                    continue
                frames = self.decoder.feed(data)
                if not frames:
                    continue
                last_frame = time.monotonic()
                self.stats.counters["crc_failures"] = self.decoder.crc_failures
                times = [self._ticks.seconds(f.t_us) for f in frames]
                self._clock_map.observe(rx, times[-1])
                for f, tb in zip(frames, times):
                    self._take(f, tb)
        except DeviceError as exc:
            self.buffer.fail(str(exc))
        except Exception as exc:
            self.buffer.fail(f"gyro bridge on {self.port}: acquisition stopped: {type(exc).__name__}: {exc}")

    def _take(self, f: bp.BridgeFrame, bridge_s: float) -> None:
        lost = self._seq.next(f.seq)
        if lost < 0:
            self.stats.count("duplicated_frames")
            return
        if lost:
            self.stats.count("dropped_frames", lost)
        t_mono = self._clock_map.host_s(bridge_s)
        t = self.clock.to_rig(t_mono)
        value, _s_ok, _par = sp.decode_rate_word(f.rate)
        flags = sp.sample_flags(f.status, f.rate)
        rate = value / self.lsb_per_deg_s
        self.buffer.add_rate(t, rate, flags)
        self.stats.add(t_mono, flags)  # the stream's regularity, on a clock that does not jump
        if f.fresh & bp.FRESH_TEMP:
            if sp.parity_ok(f.temp):
                self.buffer.add_temperature(t, sp.temperature_c(f.temp, offset_lsb=self.temp_offset_lsb,
                                                                lsb_per_c=self.temp_lsb_per_c))
            else:
                self.stats.count("temperature_parity_errors")
        if f.fresh & bp.FRESH_ACCEL:
            ax, ay, az = (a / sp.D02_ACC_LSB_PER_G for a in f.accel)
            self.latest_accel_g = (ax, ay, az)
            self.add_accel(t, ax, ay, az)

    def describe(self) -> dict[str, Any]:
        """The bridge, the part's scale factors."""
        return {"kind": "scc1300-d02", "path": "bridge", "port": self.port, "identity": self.identity,
                "rate_hz": self._rate_hz, "sensitivity_lsb_per_deg_s": self.lsb_per_deg_s,
                "temp_offset_lsb": self.temp_offset_lsb, "temp_lsb_per_c": self.temp_lsb_per_c,
                "temperature_scale": "from the rig file" if self.temp_confirmed else
                "unconfirmed (a peer library's figure; set temp_offset_lsb and temp_lsb_per_c in the rig file)"}

    def _release(self) -> None:
        try:
            self._link.write(bp.HALT)
        except DeviceError:
            pass
        self._link.close()
