"""What one row of a recorded step is: the column names, their types and the phase codes.

A step of an experiment records every reading it took, in time order, one row per reading:
gyro rate samples (``channel`` :data:`CHANNEL_RATE`) and temperature readings (``channel``
:data:`CHANNEL_TEMPERATURE`, which come at their own rate, 2 Hz on the SCC1300-D02, section 3.2
of Iozan et al. 2012).  ``phase`` says what the stage was doing: moving, settling (kept, but left
out of the means) or dwelling (averaged).  Rate rows carry the latest temperature reading at
or before them in ``temperature_c``; temperature rows carry NaN as their rate.  Where the rig has
the part's accelerometer, each of its readings is three rows (``channel``
:data:`CHANNEL_ACCEL_X`, ``_Y``, ``_Z``: along the sensing axis, to its left, up) with the
acceleration in ``accel_g``, which every other row leaves NaN (and, as rate rows, the latest
temperature reading in ``temperature_c``).

Both the session store and the recording writer use these names; this module is below both.
:class:`GyroBlock` is what a gyro hands over: its samples, as plain arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PHASE_MOVING = 0
PHASE_SETTLING = 1
PHASE_DWELL = 2
PHASE_NAMES = {PHASE_MOVING: "moving", PHASE_SETTLING: "settling", PHASE_DWELL: "dwell"}

CHANNEL_RATE = 0
CHANNEL_TEMPERATURE = 1
CHANNEL_ACCEL_X = 2
CHANNEL_ACCEL_Y = 3
CHANNEL_ACCEL_Z = 4
CHANNELS_ACCEL = (CHANNEL_ACCEL_X, CHANNEL_ACCEL_Y, CHANNEL_ACCEL_Z)

#: Columns of a step's rows, with their numpy dtypes, in order.
STEP_COLUMNS: tuple[tuple[str, str], ...] = (
    ("time_s", "float64"),
    ("rate_deg_s", "float64"),
    ("temperature_c", "float64"),
    ("stage_angle_deg", "float64"),
    ("phase", "int8"),
    ("channel", "int8"),
    ("flags", "int16"),
    ("accel_g", "float64"),
)

#: Columns of a static recording (``gyrocompass simulate``): rate samples only.
RECORDING_COLUMNS: tuple[tuple[str, str], ...] = STEP_COLUMNS[:4]

#: The columns of few distinct values (a quantised rate, the temperature's readings, the stage's
#: angle, the labels), which the Parquet writers dictionary-encode; the times and the
#: accelerometer's readings, nearly all distinct, they do not: trying a dictionary on them took
#: 60 % of a session segment's write and made it larger (a 1-h seek's segments at 1 kHz: 0.59 s
#: and 8.9 MB with every column tried, 0.28 s and 6.6 MB so).
FEW_VALUED_COLUMNS = frozenset({"rate_deg_s", "temperature_c", "stage_angle_deg", "phase", "channel", "flags"})

#: The sample times, a regular grid whose neighbours share their leading bytes: the Parquet writers
#: store them byte-stream-split, which zstd then packs far better (a 200-s segment at 1 kHz: 131 kB
#: for 311 kB with every column, and 20 ms to write for 25 ms); readers need nothing new.
GRID_COLUMNS = frozenset({"time_s"})

#: Bits of ``flags``: a sample the sensor itself marked as bad (parity, self-test), or that sat at
#: the range limit.  Flagged samples are kept in the record and left out of dwell means.
FLAG_SENSOR_FAULT = 1
FLAG_SATURATED = 2
#: A frame whose parity check failed (SCC1300-D02: odd parity over each 16-bit word).
FLAG_PARITY = 4
#: The sensor's own status said the sample is not valid (SCC1300-D02: S_OK low).
FLAG_STATUS = 8
#: The sensor's drive loop was not locked (SCC1300-D02: LOOPF_OK low).
FLAG_LOOP = 16
#: Every flag bit, with its name (reports count flagged samples by cause).
FLAG_NAMES = {FLAG_SENSOR_FAULT: "sensor fault", FLAG_SATURATED: "saturated", FLAG_PARITY: "parity error",
              FLAG_STATUS: "status not ok", FLAG_LOOP: "drive loop unlocked"}


@dataclass(frozen=True)
class GyroBlock:
    """Time-stamped samples from a gyro, with its temperature channel at its own rate.

    Attributes
    ----------
    time_s : ndarray, shape (n,)
        Sample times on the rig clock, s, increasing.
    rate_deg_s : ndarray, shape (n,)
        Rate about the sensing axis, deg/s.
    temp_time_s : ndarray, shape (m,)
        Times of the temperature readings, s, increasing.
    temperature_c : ndarray, shape (m,)
        The readings, degC.
    flags : ndarray of int16, shape (n,), optional
        Per-sample flag bits (:mod:`gyrocompass.core.records.samples`); zeros when absent.
    """

    time_s: np.ndarray
    rate_deg_s: np.ndarray
    temp_time_s: np.ndarray
    temperature_c: np.ndarray
    flags: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of rate samples."""
        return int(self.rate_deg_s.size)

    def sample_flags(self) -> np.ndarray:
        """The flags, zeros when the gyro gave none.

        Returns
        -------
        ndarray of int16, shape (n,)
            Flag bits per rate sample.
        """
        return np.zeros(self.n, dtype=np.int16) if self.flags is None else self.flags.astype(np.int16)

    def temperature_at_samples(self, previous_c: float) -> np.ndarray:
        """The latest temperature reading at or before each rate sample.

        Parameters
        ----------
        previous_c : float
            The reading that holds before this block's first one (e.g. the last reading of the
            block before), degC; NaN if none.

        Returns
        -------
        ndarray, shape (n,)
            The temperature at each rate sample, degC.
        """
        temps = np.full(self.n, float(previous_c))
        if self.temp_time_s.size:
            idx = np.searchsorted(self.temp_time_s, self.time_s, side="right") - 1
            have = idx >= 0
            temps[have] = self.temperature_c[idx[have]]
        return temps

    @staticmethod
    def empty() -> GyroBlock:
        """A block without samples.

        Returns
        -------
        GyroBlock
            Empty arrays throughout (one shared block: its arrays are read only).
        """
        return _EMPTY_BLOCK


def _empty_block() -> GyroBlock:
    e = np.empty(0)
    e.flags.writeable = False
    return GyroBlock(e, e, e, e, np.zeros(0, dtype=np.int16))


_EMPTY_BLOCK = _empty_block()


def saturation_flags(rate_deg_s: np.ndarray, range_deg_s: float) -> np.ndarray:
    """:data:`~gyrocompass.core.records.samples.FLAG_SATURATED` where a sample sits at the range limit."""
    return np.where(np.abs(rate_deg_s) >= range_deg_s, FLAG_SATURATED, 0).astype(np.int16)
