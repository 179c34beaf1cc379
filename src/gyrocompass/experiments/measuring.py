"""The steps every experiment is made of: turn, settle, dwell; and the recorder they report to.

Each step reads the gyro for everything that happened during it, so a session keeps every
reading: the samples taken while the stage moved, while it settled (kept, left out of the means)
and while it dwelt, every temperature reading and, where the rig has the part's accelerometer,
its readings during the dwells.  Every move is recorded as commanded and as read back.  A dwell's mean comes from :func:`~gyrocompass.core.estimation.measurements.summarize_dwell`
over the dwell's recorded rows, which a replay reads back to the same bits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gyrocompass.core.estimation.measurements import Dwell, dwell_from_rows
from gyrocompass.core.records.samples import (CHANNEL_RATE, CHANNEL_TEMPERATURE, CHANNELS_ACCEL, PHASE_DWELL, PHASE_MOVING,
                                      PHASE_SETTLING, STEP_COLUMNS)
from gyrocompass.devices.interfaces import Accelerometer, DeviceError, GyroBlock, Rig

#: Longest wait between two reads of the gyro while dwelling or settling, s.
READ_BLOCK_S = 60.0
#: How long a dwell waits, past its end, for a transport running behind to deliver its last
#: samples (a stream that stops altogether is the driver's to report: the bridge's after 2 s)
DWELL_CATCH_UP_S = 10.0
#: How often it looks for them meanwhile, s
CATCH_UP_POLL_S = 0.05
_NO_ROWS = {name: np.empty(0, dtype=dtype) for name, dtype in STEP_COLUMNS}


@dataclass
class StepRecorder:
    """Everything one experiment step measured, ready to become a segment and a record.

    Rows are kept block by block in acquisition order: a block's rate samples, then the
    temperature readings that came with it (:mod:`gyrocompass.core.records.samples`).
    """

    last_temperature_c: float = math.nan
    _parts: list[dict[str, np.ndarray]] = field(default_factory=list)
    moves: list[dict[str, Any]] = field(default_factory=list)
    dwells: list[dict[str, Any]] = field(default_factory=list)

    def last_rate_stamp_s(self, since: int = 0) -> float:
        """The latest rate sample's stamp in the blocks recorded after mark ``since``, s (-inf
        before the first)."""
        latest = -math.inf
        for part in self._parts[since:]:
            t = part["time_s"][part["channel"] == CHANNEL_RATE]
            if t.size:
                latest = max(latest, float(t.max()))
        return latest

    def add_block(self, block: GyroBlock, stage_angle_deg: float, phase: int, *,
                  phase_from_s: float = -math.inf, phase_until_s: float = math.inf) -> None:
        """Record a block read while the stage was in ``phase`` at ``stage_angle_deg``.

        Rows stamped before ``phase_from_s`` or after ``phase_until_s`` (rig clock, s) are
        recorded as settling instead: a transport's backlog can hand a dwell's reads samples
        measured before the dwell began, during the settling, the move or even the dwell before
        it, at the other end of a pair, which must not join this dwell's means.
        """
        n, m = block.n, int(block.temp_time_s.size)
        if n == 0 and m == 0:
            return
        temps = block.temperature_at_samples(self.last_temperature_c)
        if m:
            self.last_temperature_c = float(block.temperature_c[-1])
        self._parts.append({
            "time_s": np.concatenate((block.time_s, block.temp_time_s)),
            "rate_deg_s": np.concatenate((block.rate_deg_s, np.full(m, math.nan))),
            "temperature_c": np.concatenate((temps, block.temperature_c)),
            "stage_angle_deg": np.full(n + m, float(stage_angle_deg)),
            "phase": _phases(np.concatenate((block.time_s, block.temp_time_s)), phase, phase_from_s, phase_until_s),
            "channel": np.concatenate((np.full(n, CHANNEL_RATE, np.int8), np.full(m, CHANNEL_TEMPERATURE, np.int8))),
            "flags": np.concatenate((block.sample_flags(), np.zeros(m, np.int16))),
            "accel_g": np.full(n + m, math.nan),
        })

    def add_accel(self, readings: np.ndarray, stage_angle_deg: float, phase: int) -> None:
        """Record accelerometer readings ``(t_s, x_g, y_g, z_g)``, shape (m, 4), taken in
        ``phase`` at ``stage_angle_deg``: three rows each (:data:`~gyrocompass.core.records.samples.CHANNELS_ACCEL`)."""
        r = np.asarray(readings, dtype=float).reshape(-1, 4)
        m = r.shape[0]
        if m == 0:
            return
        self._parts.append({
            "time_s": np.repeat(r[:, 0], 3),
            "rate_deg_s": np.full(3 * m, math.nan),
            "temperature_c": np.full(3 * m, self.last_temperature_c),  # the latest reading, as rate rows
            "stage_angle_deg": np.full(3 * m, float(stage_angle_deg)),
            "phase": np.full(3 * m, phase, dtype=np.int8),
            "channel": np.tile(np.array(CHANNELS_ACCEL, dtype=np.int8), m),
            "flags": np.zeros(3 * m, np.int16),
            "accel_g": r[:, 1:].reshape(-1),
        })

    def columns(self) -> dict[str, np.ndarray]:
        """The step's rows as columns (:data:`~gyrocompass.core.records.samples.STEP_COLUMNS`)."""
        if not self._parts:
            return dict(_NO_ROWS)
        return {name: np.concatenate([p[name] for p in self._parts]).astype(dtype) for name, dtype in STEP_COLUMNS}

    def n_parts(self) -> int:
        """Blocks recorded so far (a mark for :meth:`dwell_since`)."""
        return len(self._parts)

    def dwell_since(self, mark: int, stage_angle_deg: float) -> Dwell:
        """The dwell made of the blocks recorded after ``mark``."""
        parts = self._parts[mark:]
        return dwell_from_rows({k: np.concatenate([p[k] for p in parts]) if parts else np.empty(0)
                                for k in ("time_s", "rate_deg_s", "temperature_c", "phase", "channel", "flags", "accel_g")},
                               stage_angle_deg=stage_angle_deg)


def _phases(time_s: np.ndarray, phase: int, phase_from_s: float, phase_until_s: float) -> np.ndarray:
    """``phase`` for the rows stamped from ``phase_from_s`` to ``phase_until_s``, settling for the rest."""
    out = np.full(time_s.size, phase, dtype=np.int8)
    if phase_from_s > -math.inf or phase_until_s < math.inf:
        out[(time_s < phase_from_s) | (time_s > phase_until_s)] = PHASE_SETTLING
    return out


def turn_to(rig: Rig, rec: StepRecorder, angle_deg: float, *, timeout_s: float = 600.0) -> None:
    """Move the stage to ``angle_deg`` and wait; the samples taken meanwhile are recorded."""
    before = rig.stage.angle_deg()
    t0 = rig.clock.now_s()
    rig.stage.move_to(angle_deg)
    rig.stage.wait_until_stopped(timeout_s)
    after = rig.stage.angle_deg()
    rec.add_block(rig.gyro.read(), before, PHASE_MOVING)
    rec.moves.append({"t_start_s": t0, "t_end_s": rig.clock.now_s(), "commanded_deg": float(angle_deg),
                      "read_back_before_deg": float(before), "read_back_after_deg": float(after)})


def settle(rig: Rig, rec: StepRecorder, settle_s: float) -> None:
    """Let the stage settle; these samples are kept but left out of the means."""
    if settle_s > 0:
        rig.clock.sleep(settle_s)
        rec.add_block(rig.gyro.read(), rig.stage.angle_deg(), PHASE_SETTLING)


def dwell(rig: Rig, rec: StepRecorder, dwell_s: float, *, block_s: float = READ_BLOCK_S) -> Dwell:
    """Hold still for ``dwell_s`` and summarise the gyro and its thermometer over it.

    Raises
    ------
    ValueError
        For a dwell that is not > 0 s, or one that received no usable sample.
    """
    if not (math.isfinite(dwell_s) and dwell_s > 0):
        raise ValueError(f"dwell_s={dwell_s} must be > 0 s")
    summarize = getattr(rig, "dwell_summary", None)  # a DwellSummaries rig: no samples to average
    if summarize is not None:
        d = summarize(dwell_s)
        rec.dwells.append(d.as_dict())
        return d
    accel: Accelerometer | None = getattr(rig, "accelerometer", None)
    angle = rig.stage.angle_deg()
    t_start = rig.clock.now_s()
    t_end = t_start + dwell_s
    # a read returns what is stamped up to its now: whatever is stamped before the dwell's start
    # (or after its end) came late, and is settling (a microsecond's slack for a clock's rounding)
    inside = {"phase_from_s": t_start - 1e-6, "phase_until_s": t_end + 1e-6}
    mark = rec.n_parts()
    while rig.clock.now_s() < t_end - 1e-9:
        span = min(block_s, t_end - rig.clock.now_s())
        if accel is None:
            rig.clock.sleep(span)
        else:
            # the accelerometer's readings over the block are the wait itself
            before = rig.clock.now_s()
            try:
                rec.add_accel(accel.readings_g(span), angle, PHASE_DWELL)
            except DeviceError:
                pass  # no reading in this block: the dwell's means come from the others
            if rig.clock.now_s() < before + span - 1e-9:
                rig.clock.sleep(before + span - rig.clock.now_s())
        rec.add_block(rig.gyro.read(), angle, PHASE_DWELL, **inside)
    # a transport running behind (a loaded host, a burst after a stall) has not yet delivered the
    # dwell's last samples: wait for them, a while, still here, rather than end the dwell on
    # what was measured before it
    deadline = rig.clock.now_s() + DWELL_CATCH_UP_S
    period_s = 1.0 / rig.gyro.sample_rate_hz
    while rec.last_rate_stamp_s(mark) < t_end - 1.5 * period_s and rig.clock.now_s() < deadline:
        rig.clock.sleep(CATCH_UP_POLL_S)
        rec.add_block(rig.gyro.read(), angle, PHASE_DWELL, **inside)
    d = rec.dwell_since(mark, angle)  # the accelerometer's means too, from its rows
    rec.dwells.append(d.as_dict())
    return d


def measure_at(rig: Rig, rec: StepRecorder, angle_deg: float, *, dwell_s: float, settle_s: float) -> Dwell:
    """Turn to ``angle_deg``, settle, dwell: one position of any protocol."""
    turn_to(rig, rec, angle_deg)
    settle(rig, rec, settle_s)
    return dwell(rig, rec, dwell_s)
