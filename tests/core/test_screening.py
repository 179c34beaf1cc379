import numpy as np

from gyrocompass.core.records.screening import screen_outliers
from gyrocompass.core.records.sources import ArraySource


def test_clean_noise_with_drift_is_not_flagged():
    rng = np.random.default_rng(1)
    y = rng.normal(size=2_000_000) * 0.06 + np.linspace(0, 0.5, 2_000_000)
    r = screen_outliers(ArraySource(y))
    assert not r.flagged
    assert abs(r.noise_sd - 0.06) < 0.003


def test_spikes_are_found_where_they_are():
    rng = np.random.default_rng(2)
    y = rng.normal(size=100_000)
    where = [100, 5000, 77_777]
    y[where] += [30.0, -25.0, 40.0]
    r = screen_outliers(ArraySource(y))
    assert r.count == 3
    assert r.first_indices == where


def test_quantised_record_is_not_flagged():
    rng = np.random.default_rng(3)
    y = np.round(rng.normal(size=200_000) * 0.3 / 0.05) * 0.05
    assert not screen_outliers(ArraySource(y)).flagged


def test_identical_runs_across_chunks_match_a_plain_count():
    # runs counted chunk by chunk (the screening pass) against a sample-by-sample count
    from gyrocompass.core.records.screening import _Runs

    def plain(y):
        runs, start = [], 0
        for i in range(1, len(y) + 1):
            if i == len(y) or y[i] != y[i - 1]:
                runs.append((i - start, start))
                start = i
        longest = max(r[0] for r in runs)
        return longest, next(s for n, s in runs if n == longest), sum(n for n, _ in runs if n >= 1000)

    rng = np.random.default_rng(3)
    for _ in range(60):
        parts = [np.full(int(rng.integers(1, 3000)), float(rng.integers(0, 3))) if rng.integers(0, 3) == 0
                 else np.round(rng.normal(size=int(rng.integers(1, 3000))), int(rng.integers(0, 3)))
                 for _ in range(int(rng.integers(1, 8)))]
        y = np.concatenate(parts)
        for chunk in (1, 7, 1000, 4096, 1 << 20):
            runs = _Runs()
            for s in range(0, y.size, chunk):
                runs.feed(y[s:s + chunk], s)
            got = runs.report()
            assert (got["longest_run"], got["longest_run_start"], got["stuck_samples"]) == plain(y)


def test_spikes_found_chunk_by_chunk_match_the_definition():
    # a spike: residual |y_i - (y_{i-1} + y_{i+1}) / 2| above the limit and at least both
    # neighbours' (the record's two end samples have none); fed in chunks of any size
    from gyrocompass.core.records.screening import OutlierScreen

    rng = np.random.default_rng(5)
    for trial in range(80):
        n = int(rng.integers(3, 3000))
        y = rng.normal(size=n)
        at = rng.integers(0, n, size=int(rng.integers(0, 15)))
        y[at] += 30 * rng.normal(size=at.size)
        src = ArraySource(y)
        ref = screen_outliers(src, chunk=1 << 20)
        e = np.zeros(n)
        e[1:-1] = np.abs(y[1:-1] - 0.5 * (y[:-2] + y[2:]))
        limit = ref.threshold * ref.noise_sd * np.sqrt(1.5)
        pad = np.concatenate(([0.0], e, [0.0]))
        peaks = np.flatnonzero((e > limit) & (e >= pad[:-2]) & (e >= pad[2:]))
        assert ref.count == peaks.size and ref.first_indices == peaks[:20].tolist()
        # and the largest residual, whichever chunk holds it (most chunks are only counted)
        assert ref.max_score == (e.max() / (ref.noise_sd * np.sqrt(1.5)) if ref.noise_sd > 0 else 0.0)
        for chunk in (1, 3, 4, 5, 777):
            screen = OutlierScreen(src)
            for s in range(0, n, chunk):
                screen.feed(y[s:s + chunk], s)
            got = screen.report()
            assert (got.count, got.first_indices, got.max_score) == (ref.count, ref.first_indices, ref.max_score)
