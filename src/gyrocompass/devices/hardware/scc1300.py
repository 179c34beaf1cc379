"""The SCC1300-D02 gyro (and its accelerometer) over an SPI port: start-up, rate, status,
temperature, acceleration, each frame checked (:mod:`.scc1300_protocol` has the frame format).

Every rate sample carries its flags (:mod:`gyrocompass.core.records.samples`): a broken parity on either
word sets ``FLAG_PARITY``, S_OK low in the rate word ``FLAG_STATUS``, LOOPF_OK low in the status
word ``FLAG_LOOP``.  Flagged samples are kept in the session and left out of dwell means (a dwell
says how many it left out).
"""

from __future__ import annotations

import time
from typing import Any

from gyrocompass.devices.hardware import scc1300_protocol as p
from gyrocompass.devices.hardware.spi import SpiPort
from gyrocompass.devices.interfaces import DeviceError

#: the power-up wait of the start-up sequence (TN92)
POWER_UP_S = 0.8


class SCC1300:
    """The part on its SPI ports (see the module notes).

    Parameters
    ----------
    gyro_port : SpiPort
        The gyro's port.
    accel_port : SpiPort or None
        The accelerometer's port (its own chip select), if wired.
    sensitivity_lsb_per_deg_s : float
        50 on the D02 (data sheet).
    temp_offset_lsb, temp_lsb_per_c : float
        The temperature conversion ``(raw14 + offset) / scale`` (unconfirmed default; see
        :mod:`.scc1300_protocol`).
    """

    def __init__(self, gyro_port: SpiPort, accel_port: SpiPort | None = None, *,
                 sensitivity_lsb_per_deg_s: float = p.D02_LSB_PER_DEG_S, temp_offset_lsb: float = p.TEMP_OFFSET_LSB,
                 temp_lsb_per_c: float = p.TEMP_LSB_PER_C, temp_confirmed: bool = False) -> None:
        if not sensitivity_lsb_per_deg_s > 0 or not temp_lsb_per_c > 0:
            raise ValueError("the sensitivity and the temperature scale must be > 0")
        self.gyro_port, self.accel_port = gyro_port, accel_port
        self.lsb_per_deg_s = float(sensitivity_lsb_per_deg_s)
        self.temp_offset_lsb, self.temp_lsb_per_c = float(temp_offset_lsb), float(temp_lsb_per_c)
        self.temp_confirmed = temp_confirmed
        self.ic_id: int | None = None
        self.soft_resets = 0

    def _read(self, address: int) -> tuple[int, int]:
        status, data = p.split_frame(self.gyro_port.exchange(p.gyro_frame(address)))
        return status, data

    def start(self, *, power_up_s: float = POWER_UP_S) -> None:
        """The start-up sequence (TN92): wait out the power-up, read STATUS twice to clear its
        flags, re-read it if S_OK stays low, soft-reset once if LOOPF_OK stays low.

        Raises
        ------
        DeviceError
            No valid answer (a part that is absent, unpowered or on the wrong chip select), or a
            drive loop that will not lock after a reset.
        """
        time.sleep(power_up_s)
        for attempt in range(2):
            words = [self._read(p.STATUS) for _ in range(2)]
            status, data = words[-1]
            if (status, data) in ((0xFFFF, 0xFFFF), (0, 0)):
                raise DeviceError(f"SCC1300: no answer on SPI (MISO reads {data:#06x}); check power, wiring, chip select")
            s_ok, loop_ok, par = p.decode_status_word(data)
            if not par:
                raise DeviceError(f"SCC1300: the STATUS word {data:#06x} fails its parity; check the SPI mode (0) and clock")
            if not s_ok:
                s_ok, loop_ok, par = p.decode_status_word(self._read(p.STATUS)[1])
            if loop_ok and s_ok:
                break
            if attempt == 0:
                self.soft_reset(power_up_s=power_up_s)
        else:
            raise DeviceError("SCC1300: the status stays bad after a soft reset "
                              f"(S_OK {'high' if s_ok else 'low'}, LOOPF_OK {'high' if loop_ok else 'low'})")
        self.ic_id = self._read(p.IC_ID)[1] >> 1
        if self.accel_port is not None:
            self.accel_port.exchange(p.accel_frame(p.ACC_INT_STATUS))
            self.accel_port.exchange(p.accel_frame(p.ACC_CTRL, write_data=0))
            time.sleep(0.01)

    def soft_reset(self, *, power_up_s: float = POWER_UP_S) -> None:
        """Write the reset bit of IC_ID and wait out the start-up."""
        self.gyro_port.exchange(p.gyro_frame(p.IC_ID, write_data=p.SOFT_RESET))
        self.soft_resets += 1
        time.sleep(power_up_s)

    def read_rate(self) -> tuple[float, int]:
        """One rate sample: (deg/s, flags)."""
        status, data = self._read(p.RATE_X)
        return p.decode_rate_word(data)[0] / self.lsb_per_deg_s, p.sample_flags(status, data)

    def read_temperature(self) -> float | None:
        """The temperature, degC, or None when its word fails its parity."""
        _status, data = self._read(p.TEMP)
        if not p.parity_ok(data):
            return None
        return p.temperature_c(data, offset_lsb=self.temp_offset_lsb, lsb_per_c=self.temp_lsb_per_c)

    @property
    def has_accelerometer(self) -> bool:
        """Whether the accelerometer's port is wired."""
        return self.accel_port is not None

    def read_accel_g(self) -> tuple[float, float, float] | None:
        """The three accelerations, g (None without an accelerometer port)."""
        if self.accel_port is None:
            return None
        regs = [self.accel_port.exchange(p.accel_frame(p.ACC_X_LSB + k))[1] for k in range(6)]
        return tuple(p.accel_axis(regs[2 * k], regs[2 * k + 1]) / p.D02_ACC_LSB_PER_G for k in range(3))  # type: ignore[return-value]

    def describe(self) -> dict[str, Any]:
        """The part, its transport and its scale factors (the temperature's marked unconfirmed)."""
        return {"kind": "scc1300-d02", "ic_id": self.ic_id, "transport": self.gyro_port.describe(),
                "accelerometer": None if self.accel_port is None else self.accel_port.describe(),
                "sensitivity_lsb_per_deg_s": self.lsb_per_deg_s, "temp_offset_lsb": self.temp_offset_lsb,
                "temp_lsb_per_c": self.temp_lsb_per_c,
                "temperature_scale": "from the rig file" if self.temp_confirmed else
                "unconfirmed (a peer library's figure; set temp_offset_lsb and temp_lsb_per_c in the rig file)",
                "soft_resets": self.soft_resets}

    def close(self) -> None:
        """Close the ports."""
        self.gyro_port.close()
        if self.accel_port is not None:
            self.accel_port.close()
