"""A transport's backlog must not put one position's samples into another's dwell.

A loaded host hands its reads samples late (USB and pty buffers, a starved reading thread): the
first read of a dwell can return samples measured before the dwell began, during the settling,
the move, or the last second of the dwell before it, at the other end of a pair.  The emulated lab
failed so once beside a CPU hog: a sweep's heading came out 12.5 deg off inside a 2.9-deg 2-sigma.

The rig here is written in the test: a clock, a stage that only reports its angle, and a gyro
whose samples are the Earth rate a levelled axis senses at the heading it had when each was
measured, so a late sample carries the other position's rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrocompass.core.records.samples import CHANNEL_RATE, PHASE_DWELL, PHASE_SETTLING, GyroBlock
from gyrocompass.experiments.measuring import StepRecorder, dwell, settle, turn_to

FS_HZ = 1000.0
RATE_AT = {0.0: 0.002, 180.0: -0.002}  # deg/s: east and west at the stage's two ends
LATE_S = 0.8  # how far behind the transport runs at the dwell's first read


class _Clock:
    def __init__(self):
        self.t = 0.0

    def now_s(self):
        return self.t

    def sleep(self, s):
        self.t += s


class _Stage:
    def __init__(self, clock, log):
        self.clock, self.log, self.angle = clock, log, 0.0

    def angle_deg(self):
        return self.angle

    def move_to(self, a):
        self.log.append((self.clock.t, a))  # the move is instant; the samples know when it was
        self.angle = a % 360.0

    def wait_until_stopped(self, timeout_s):
        pass


class _LateGyro:
    """Samples on a 1-kHz grid; a read returns those stamped up to now, or while ``late`` is set
    only those up to now - LATE_S: the rest come with a later read."""

    sample_rate_hz = FS_HZ

    def __init__(self, clock, moves):
        self.clock, self.moves, self.k, self.late = clock, moves, 0, False

    def _heading_at(self, t):
        a = 0.0
        for t_move, angle in self.moves:
            if t_move <= t:
                a = angle % 360.0
        return a

    def read(self):
        upto = self.clock.t - (LATE_S if self.late else 0.0)
        n = int(math.floor(upto * FS_HZ + 1e-9)) + 1 - self.k
        t = (self.k + np.arange(max(n, 0))) / FS_HZ
        self.k += max(n, 0)
        rate = np.array([RATE_AT[self._heading_at(x)] for x in t])
        return GyroBlock(t, rate, np.empty(0), np.empty(0))


class _Rig:
    def __init__(self):
        self.clock = _Clock()
        self.moves = []
        self.stage = _Stage(self.clock, self.moves)
        self.gyro = _LateGyro(self.clock, self.moves)


def _rate_rows(rec):
    cols = rec.columns()
    rows = cols["channel"] == CHANNEL_RATE
    return cols["time_s"][rows], cols["phase"][rows]


def test_a_dwell_keeps_what_was_measured_during_it_and_waits_for_it():
    rig, rec = _Rig(), StepRecorder()
    rig.gyro.late = True  # every read runs 0.8 s behind
    first = dwell(rig, rec, 2.0)  # at 0 deg, 0 to 2 s
    # it waited for its last samples: all of them, and nothing measured after it
    assert first.rate_deg_s == pytest.approx(RATE_AT[0.0], abs=1e-12)
    assert first.n == pytest.approx(2.0 * FS_HZ, abs=1)
    assert 2.79 <= rig.clock.now_s() <= 2.9
    turn_to(rig, rec, 180.0)  # at about 2.85 s; its read gets what was measured up to 2.05 s
    move_s = rig.moves[-1][0]
    settle(rig, rec, 0.2)
    t_start = rig.clock.now_s()
    second = dwell(rig, rec, 2.0)
    # its first read brought 0.6 s measured at 0 deg, before the move, and its mean has none of it:
    # only the 180-deg position's rate, from the samples stamped inside the dwell, all of them
    assert second.rate_deg_s == pytest.approx(RATE_AT[180.0], abs=1e-12)
    assert second.n == pytest.approx(2.0 * FS_HZ, abs=1)
    t, phase = _rate_rows(rec)
    # nothing is lost: every sample on the grid is recorded once, the late ones as settling
    assert np.array_equal(np.sort(t), np.arange(t.size) / FS_HZ)
    before_move = (t > 2.0 + 1e-6) & (t < move_s)
    assert before_move.sum() > 0.5 * FS_HZ and np.all(phase[before_move] == PHASE_SETTLING)
    inside = (t >= t_start - 1e-6) & (t <= t_start + 2.0 + 1e-6)
    assert np.all(phase[inside] == PHASE_DWELL) and np.all(phase[~inside & (t > 2.0 + 1e-6)] != PHASE_DWELL)


def test_a_gyro_on_time_is_read_as_before():
    # no backlog: no wait past the dwell's end, and the dwell is what its reads returned
    rig, rec = _Rig(), StepRecorder()
    d = dwell(rig, rec, 2.0)
    assert rig.clock.now_s() == 2.0 and d.n == 2001
    t, phase = _rate_rows(rec)
    assert np.all(phase == PHASE_DWELL) and t.size == 2001
