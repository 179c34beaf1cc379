"""Allan deviations against published values, allantools and closed forms."""

import math

import allantools
import numpy as np
import pytest

from conftest import nbs14_1000
from gyrocompass.core.allan import allan_deviation, analyse_source, ArraySource
from gyrocompass.core.allan.confidence import edf_greenhall, identify_alpha

# NIST SP 1065 (2008), table 31: NBS14 1000-point data set, tau = 1, 10, 100.
NBS14_1000 = {
    "adev": [2.922319e-01, 9.965736e-02, 3.897804e-02],
    "oadev": [2.922319e-01, 9.159953e-02, 3.241343e-02],
    "mdev": [2.922319e-01, 6.172376e-02, 2.170921e-02],
    "hdev": [2.943883e-01, 1.052754e-01, 3.910860e-02],
    "ohdev": [2.943883e-01, 9.581083e-02, 3.237638e-02],
}


@pytest.mark.parametrize("kind", sorted(NBS14_1000))
def test_nbs14_to_seven_digits(kind):
    r = allan_deviation(nbs14_1000(), fs_hz=1.0, taus=[1, 10, 100], kinds=[kind])
    # 7 significant digits: within one unit of the 7th digit of the published value (the table
    # truncates: HDEV(100) is 3.9108606e-02 here and in allantools, printed as 3.910860e-02).
    for got, ref in zip(r[kind].value, NBS14_1000[kind]):
        assert abs(got - ref) <= 1.0e-6 * 10 ** math.floor(math.log10(ref))


def test_nbs14_phase_input_gives_the_same():
    y = nbs14_1000()
    phase = np.concatenate(([0.0], np.cumsum(y)))
    r = allan_deviation(phase, fs_hz=1.0, taus=[1, 10, 100], kinds=["oadev"], data_type="phase")
    np.testing.assert_allclose(r["oadev"].value, NBS14_1000["oadev"], rtol=2e-7)


REFERENCE = {"adev": allantools.adev, "oadev": allantools.oadev, "mdev": allantools.mdev,
             "hdev": allantools.hdev, "ohdev": allantools.ohdev, "tdev": allantools.tdev, "totdev": allantools.totdev}


@pytest.mark.parametrize("kind", sorted(REFERENCE))
def test_agrees_with_allantools_on_random_data(kind):
    rng = np.random.default_rng(7)
    n = 50_000
    y = 0.3 * rng.normal(size=n) + 1e-3 * np.cumsum(rng.normal(size=n)) + 5.0
    r = allan_deviation(y, fs_hz=50.0, taus="decade", kinds=[kind])
    t, dev, _, ns = REFERENCE[kind](y, rate=50.0, data_type="freq", taus=r.taus_s)
    assert len(dev) >= 8
    np.testing.assert_allclose(r[kind].value[: len(dev)], dev, rtol=1e-9)
    np.testing.assert_array_equal(r[kind].n_terms[: len(dev)], ns.astype(int))


@pytest.mark.parametrize("chunk,window", [(1000, 64), (777, 5000), (1 << 18, 1 << 22)])
def test_window_and_stream_paths_agree(chunk, window):
    rng = np.random.default_rng(11)
    y = rng.normal(size=60_000) + np.cumsum(rng.normal(size=60_000)) * 0.02
    kinds = ["adev", "oadev", "mdev", "hdev", "ohdev"]
    ref = allan_deviation(y, fs_hz=10.0, kinds=kinds)
    got = analyse_source(ArraySource(y), fs_hz=10.0, kinds=kinds, chunk=chunk, window_span=window, threads=1)
    for k in kinds:
        np.testing.assert_allclose(got[k].value, ref[k].value, rtol=1e-9)


@pytest.mark.parametrize("threads,rows_bytes", [(1, None), (2, None), (2, 512)])
def test_every_chunking_and_window_agrees_with_allantools(threads, rows_bytes, monkeypatch):
    # chunks of one sample and of the whole record, a window of one lag (every lag a chain of
    # rate differences, modified and Hadamard ones too) and of many: each kind against allantools
    # wherever the tau grid gives it a value; and with the chains' rows held to 512 bytes, each
    # chunk served in parts of a few samples
    import itertools

    from gyrocompass.core.allan import deviations

    if rows_bytes is not None:
        monkeypatch.setattr(deviations, "_CHAIN_ROWS_BYTES", rows_bytes)

    kinds = ["adev", "oadev", "mdev", "hdev", "ohdev"]
    checked = 0
    for n, chunk, window in itertools.product([9, 257, 1000], [1, 3, 1000], [1, 64]):
        y = np.random.default_rng(n + chunk).normal(size=n) + 3.0
        got = analyse_source(ArraySource(y), fs_hz=2.0, taus="octave", kinds=kinds, chunk=chunk, window_span=window,
                             threads=threads)
        for kind in kinds:
            ok = np.isfinite(got[kind].value)
            assert ok[0]
            _, dev, _, ns = REFERENCE[kind](y, rate=2.0, data_type="freq", taus=got.taus_s[ok])
            np.testing.assert_allclose(got[kind].value[ok], dev, rtol=1e-9, err_msg=f"{kind} n={n} chunk={chunk} window={window}")
            np.testing.assert_array_equal(got[kind].n_terms[ok], ns.astype(int))
            checked += int(ok.sum())
    assert checked > 400


def test_two_threads_give_the_same_result():
    rng = np.random.default_rng(12)
    y = rng.normal(size=40_000)
    a = analyse_source(ArraySource(y), fs_hz=1.0, kinds=["oadev", "mdev"], window_span=256, threads=1)
    b = analyse_source(ArraySource(y), fs_hz=1.0, kinds=["oadev", "mdev"], window_span=256, threads=2)
    for k in ("oadev", "mdev"):
        np.testing.assert_array_equal(a[k].value, b[k].value)


def test_white_noise_slope_is_minus_half():
    rng = np.random.default_rng(3)
    y = rng.normal(size=400_000)
    r = allan_deviation(y, fs_hz=1.0, taus=[1, 10, 100, 1000])
    slope = np.polyfit(np.log10(r.taus_s), np.log10(r["oadev"].value), 1)[0]
    assert slope == pytest.approx(-0.5, abs=0.03)
    # and the level: sigma / sqrt(tau)
    np.testing.assert_allclose(r["oadev"].value, 1.0 / np.sqrt(r.taus_s), rtol=0.12)


def test_linear_in_scale_and_blind_to_offset():
    rng = np.random.default_rng(4)
    y = rng.normal(size=20_000)
    a = allan_deviation(y, fs_hz=2.0, kinds=["oadev", "hdev"])
    b = allan_deviation(-3.5 * y + 100.0, fs_hz=2.0, kinds=["oadev", "hdev"])
    for k in ("oadev", "hdev"):
        np.testing.assert_allclose(b[k].value, 3.5 * a[k].value, rtol=1e-9)


def test_constant_input_gives_zero():
    r = allan_deviation(np.full(5000, 0.25), fs_hz=1.0, kinds=["adev", "oadev", "mdev", "hdev"])
    for k in ("adev", "oadev", "mdev", "hdev"):
        v = r[k].value[np.isfinite(r[k].value)]
        assert v.size >= 9 and np.all(np.abs(v) < 1e-12)


def test_taus_are_whole_samples_and_reported_as_such():
    y = np.random.default_rng(0).normal(size=10_000)
    r = allan_deviation(y, fs_hz=3.0, taus=[1.0, 2.5])
    np.testing.assert_array_equal(r.m, [3, 8])  # round(tau * fs)
    np.testing.assert_allclose(r.taus_s, [1.0, 8 / 3])


def test_tau_grid_stops_where_too_few_bins_remain():
    y = np.random.default_rng(0).normal(size=1000)
    r = allan_deviation(y, fs_hz=1.0, taus="octave")
    assert r.m[-1] == 128 and 1000 // r.m[-1] >= 4
    with pytest.raises(ValueError, match="needs at least"):
        allan_deviation(y, fs_hz=1.0, taus=[500.0])
    with pytest.raises(ValueError, match="shorter than one sample"):
        allan_deviation(y, fs_hz=1.0, taus=[0.1])


def test_nan_is_named_with_its_index():
    y = np.zeros(1000)
    y[637] = np.nan
    with pytest.raises(ValueError, match="sample 637"):
        allan_deviation(y, fs_hz=1.0)


@pytest.mark.parametrize(
    "alpha,d,m,overlapping,modified",
    [(0, 2, 1, True, False), (0, 2, 10, True, False), (-1, 2, 100, True, False), (-2, 2, 10, False, False),
     (0, 2, 10, True, True), (-1, 2, 50, True, True), (1, 2, 10, True, False), (2, 2, 10, True, False),
     (0, 3, 10, True, False), (-3, 3, 20, True, False), (-1, 2, 2000, True, False)],
)
def test_edf_matches_allantools_greenhall(alpha, d, m, overlapping, modified):
    n = 20_000
    ours = edf_greenhall(alpha=alpha, d=d, m=m, n_phase=n, overlapping=overlapping, modified=modified)
    ref = allantools.edf_greenhall(alpha=alpha, d=d, m=m, N=n, overlapping=overlapping, modified=modified)
    assert ours == pytest.approx(ref, rel=1e-9)


@pytest.mark.parametrize("alpha", [0, -1, -2, 2])
def test_noise_identification(alpha):
    rng = np.random.default_rng(5)
    n = 4096
    if alpha == 0:
        y = rng.normal(size=n)
    elif alpha == -2:
        y = np.cumsum(rng.normal(size=n))
    elif alpha == 2:
        y = np.diff(rng.normal(size=n + 1))
    else:
        # flicker: shape white noise by 1/sqrt(f)
        f = np.fft.rfftfreq(n)
        spec = np.fft.rfft(rng.normal(size=n))
        spec[1:] /= np.sqrt(f[1:])
        spec[0] = 0
        y = np.fft.irfft(spec, n)
    assert identify_alpha(y) == alpha


def test_confidence_intervals_cover_the_truth():
    # White rate noise of unit deviation: the true OADEV is 1/sqrt(tau).  68.3 % intervals must
    # contain it in 68.3 % of 1000 seeds.  The band +-0.045 is 3.1 binomial sd (0.0147): a right
    # interval passes with probability 0.998 at each tau; one that covers 61.8 % or 74.6 % passes
    # with probability 0.1 at most at each tau, one that covers 60 % or 76 %, 0.011 (binomial)
    from scipy.stats import binom

    # The same for TOTDEV, whose EDF is SP 1065's b T / tau - c.
    n = 1000
    hits = []
    for seed in range(n):
        y = np.random.default_rng(1000 + seed).normal(size=4000)
        r = allan_deviation(y, fs_hz=1.0, taus=[4, 64, 512], kinds=("oadev", "totdev"))
        truth = 1.0 / np.sqrt(r.taus_s)
        hits.append([(r[k].ci_low <= truth) & (truth <= r[k].ci_high) for k in ("oadev", "totdev")])
    count = np.sum(hits, axis=0)  # kind x tau
    lo, hi = int(np.ceil((0.683 - 0.045) * n)), int(np.floor((0.683 + 0.045) * n))
    def passes(p):
        return binom.cdf(hi, n, p) - binom.cdf(lo - 1, n, p)

    assert passes(0.683) > 0.998 and max(passes(0.618), passes(0.746)) < 0.103  # the power claimed above
    assert np.all((lo <= count) & (count <= hi)), count / n


def test_ci_uses_requested_confidence():
    y = np.random.default_rng(2).normal(size=5000)
    a = allan_deviation(y, fs_hz=1.0, taus=[10], confidence=0.683)["oadev"]
    b = allan_deviation(y, fs_hz=1.0, taus=[10], confidence=0.95)["oadev"]
    assert b.ci_low[0] < a.ci_low[0] < a.value[0] < a.ci_high[0] < b.ci_high[0]


@pytest.mark.parametrize("threads", [1, 2])
def test_a_record_that_starts_far_from_its_mean(threads):
    # the pass serves the window's lags from the phase about the first chunk's mean (the
    # record's is not known yet): a start 1000 noise deviations off makes that phase climb by
    # about 1e3 a sample, and still allantools' figures hold, on the window's lags and on the
    # chains' (whose first terms come from that phase)
    rng = np.random.default_rng(5)
    n = 60_000
    y = rng.normal(size=n) + 2e-3 * np.cumsum(rng.normal(size=n))
    y[:1500] += 1000.0
    got = analyse_source(ArraySource(y), fs_hz=10.0, taus="octave", kinds=["oadev", "mdev", "ohdev"],
                         chunk=1000, window_span=2000, threads=threads)
    assert (got.m * 2 > 2000).any() and (got.m * 3 <= 2000).any()  # lags of the window and chains
    for kind in ("oadev", "mdev", "ohdev"):
        t, dev, _, _ = REFERENCE[kind](y, rate=10.0, data_type="freq", taus=got.taus_s)
        np.testing.assert_allclose(got[kind].value[: len(dev)], dev, rtol=1e-8)


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("where", [3, 2999, 45_678])
def test_a_sample_that_is_not_finite_is_named(threads, where):
    from gyrocompass.core.allan.deviations import NonFiniteSampleError

    y = np.random.default_rng(2).normal(size=60_000)
    y[where] = np.nan
    y[where + 7000] = np.inf  # a later one is not the one named
    with pytest.raises(NonFiniteSampleError) as err:
        analyse_source(ArraySource(y), fs_hz=10.0, chunk=1000, window_span=2000, threads=threads)
    assert err.value.index == where
