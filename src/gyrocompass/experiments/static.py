"""A static recording: the stage holds still while the gyro streams (the ``characterize``
protocol's core, and ``gyrocompass simulate``)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

from gyrocompass.devices.interfaces import GyroBlock, Rig


class BlockSink(Protocol):
    """Where a static recording's blocks go (a recording writer)."""
    def write(self, block: GyroBlock, stage_angle_deg: float) -> None:
        """Take one block read at the stage angle."""
        ...


def record_static(
    rig: Rig,
    duration_s: float,
    sink: BlockSink,
    *,
    block_s: float = 60.0,
    progress: Callable[[float], None] | None = None,
) -> int:
    """Record ``duration_s`` of samples at the stage's current angle into ``sink``.

    Returns the number of samples written.  ``progress`` gets the seconds just recorded.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s={duration_s} must be > 0 s")
    end = rig.clock.now_s() + duration_s
    angle = rig.stage.angle_deg()
    n = 0
    while True:
        now = rig.clock.now_s()
        if now >= end:
            break
        step = min(block_s, end - now)
        rig.clock.sleep(step)
        block: GyroBlock = rig.gyro.read()
        sink.write(block, angle)
        n += block.n
        if progress is not None:
            progress(step)
    return n
