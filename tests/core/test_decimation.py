"""The view's buffers stay the same size however long the run, and keep what a reader must see."""

from __future__ import annotations

import numpy as np
import pytest

from gyrocompass.core.records.decimation import MinMaxSeries, PointSeries


def test_a_sixteen_hour_trace_fits_the_buckets_and_keeps_its_spikes():
    rng = np.random.default_rng(7)
    m = MinMaxSeries(capacity=500, first_width_s=0.25)
    every = []
    for block in range(16 * 12):  # 16 h in 5-min blocks at 20 Hz
        t = block * 300.0 + np.arange(0, 300.0, 0.05)
        v = rng.normal(0.0, 0.1, t.size)
        if block == 97:
            v[1234] = 7.5  # one spike, one sample
        if block == 150:
            v[10] = -3.25
        m.add(t, v)
        every.append(v)
        assert len(m.columns()["t_s"]) <= 500 and m._lo.size == 500  # the arrays never grow
    allv = np.concatenate(every)
    c = m.columns()
    assert max(c["max"]) == 7.5 and min(c["min"]) == -3.25  # a spike survives every merge
    # the bucket means are means of what fell in them: their sample-weighted mean is the overall one
    n = m._n[: m.used][m._n[: m.used] > 0]
    assert np.sum(np.array(c["mean"]) * n) / n.sum() == pytest.approx(allv.mean(), abs=1e-12)
    assert n.sum() == allv.size
    assert c["t_s"][-1] > 15.9 * 3600 and np.all(np.diff(c["t_s"]) > 0)


def test_non_finite_samples_are_left_out():
    m = MinMaxSeries(capacity=10)
    m.add(np.array([0.0, 1.0, 2.0]), np.array([1.0, np.nan, np.inf]))
    c = m.columns()
    assert c["max"] == [1.0] and c["min"] == [1.0]


def test_points_thin_evenly_and_the_latest_is_kept():
    p = PointSeries(("t_s", "v"), capacity=100)
    for i in range(10_000):
        p.add(i, 2 * i)
    cols = p.columns()
    t = np.array(cols["t_s"])
    assert len(t) <= 101 and t[-1] == 9999 and t[0] == 0
    gaps = np.diff(t[:-1])
    assert gaps.max() == gaps.min()  # evenly spread, the latest added at the end
    assert cols["v"][-1] == 2 * 9999 and p.total == 10_000


def test_bad_arguments():
    with pytest.raises(ValueError):
        MinMaxSeries(capacity=1)
    with pytest.raises(ValueError):
        PointSeries(("a",), capacity=2)
    with pytest.raises(ValueError, match="values"):
        PointSeries(("a", "b")).add(1.0)
