"""Allan-family deviations of rate data in one streaming pass with bounded memory.

Model
-----
Input is a rate ``y`` (deg/s, rad/s, ... any unit: deviations come back in the same unit),
sampled every ``tau0 = 1/fs``.  Its phase (the integrated angle) is ``x[k] = tau0 * sum_{i<k} y_i``,
``k = 0..N``.  With ``tau = m tau0``:

- ADEV, eq. (1) of Iozan et al. 2012 (non-overlapping bins of ``m`` samples):
  ``AVAR = 1/(2(n-1)) sum (ybar_{j+1} - ybar_j)^2``, identical to the second difference of the
  phase at lag ``m`` taken at starts ``i = 0, m, 2m, ...``.
- OADEV: the same second difference at every start ``i`` (NIST SP 1065 eq. 14).
- MDEV: the second difference averaged over ``m`` adjacent starts (NIST SP 1065 eq. 15).
- HDEV / OHDEV: third differences at starts ``0, m, 2m, ...`` / every start (NIST SP 1065 eqs.
  17-18).

Algorithm
---------
One pass over the record, with its reads on a thread of their own a few chunks ahead
(:class:`_ReadAhead`; no source is ever read from two threads at once), and a second only for
the modified variance's longest lags.  The first pass checks every sample is finite, takes the
mean, records the phase at chunk boundaries, and serves every lag short enough for a sliding
window of the phase (all but a few of the longest) as it goes; that phase is taken about the mean
of the first chunk, since the record's mean is not known yet (the phase of a constant rate is a
straight line, which has no second or third difference: the deviations do not depend on the
choice; it only keeps the phase small).  The longest lags' second and third differences need no
phase: with ``x_{k+1} - x_k = y_k``, each term follows from the one before it,
``d_{i+1} = d_i + y_{i+2m} - 2 y_{i+m} + y_i`` (third difference:
``+ y_{i+3m} - 3 y_{i+2m} + 3 y_{i+m} - y_i``), so the reading thread reads the rates ``m``,
``2m`` (``3m``) samples ahead of the pass and carries these chains along (:class:`_Chains`),
each from its first term, summed before the pass.  The second pass, for the modified variance's long lags (a running
window sum of ``m`` second differences, whose start is not known until the first pass has passed
``3m``), walks the record again with the main reader and extra sequential readers ``m``, ``2m``,
``3m`` samples ahead, which start from the phase the first pass recorded.  Memory is bounded by
the window (about 70 MB by default) whatever the record length; nothing holds the whole record.
The sums themselves run in compiled loops (:mod:`._kernels`) that serve every tau from each
cache-sized block of the phase.  A long lag's first window sum comes from the identity
``sum_{i=j}^{j+m-1} (x_{i+2m} - 2x_{i+m} + x_i) = X_{j+3m} - 3X_{j+2m} + 3X_{j+m} - X_j`` with ``X``
the cumulative sum of the phase.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from gyrocompass.core.allan import _kernels as _k
from gyrocompass.core.allan import confidence as _ci
from gyrocompass.core.allan.taus import averaging_factors, max_averaging_factor
from gyrocompass.core.records.sources import ArraySource, RateSource, read_into

from gyrocompass.core.allan.kinds import DEFAULT_CONFIDENCE, KIND_ORDER, KINDS  # noqa: F401 (re-exported)

#: TOTDEV reads the whole record into memory (8 bytes a sample, three times over): at most this.
TOTDEV_MAX_SAMPLES = 50_000_000

#: Starts processed per step of the window jobs: small enough to keep the phase in cache.
_BLOCK = 1 << 15

#: Chunks read ahead of the sums in the first pass (a Parquet row group of 2**20 samples is four
#: chunks: its decode overlaps the sums of the chunks before it) and in the second (six reads a
#: step): 2 MB a chunk and reader.
_FIRST_PASS_DEPTH = 4
_SECOND_PASS_DEPTH = 2

#: Bins collected per tau for noise identification (lag-1 autocorrelation).
NOISE_ID_MAX_BINS = 1 << 16


class NonFiniteSampleError(ValueError):
    """A NaN or infinite sample in the input."""

    def __init__(self, index: int, value: float) -> None:
        super().__init__(f"sample {index} is {value!r}: rate data must be finite (NaN or inf found)")
        self.index = index


@dataclass(frozen=True)
class Deviation:
    """One deviation over the tau grid, in the input's rate unit.

    ``value``, ``ci_low`` and ``ci_high`` are NaN where the tau is too long for this kind.
    """

    kind: str
    value: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    edf: np.ndarray
    n_terms: np.ndarray


@dataclass(frozen=True)
class AllanResult:
    """Deviations of one recording over one tau grid.

    Attributes
    ----------
    fs_hz : float
        Sampling rate, Hz.
    n_samples : int
        Number of rate samples analysed.
    m : ndarray of int
        Averaging factors (samples per bin).
    taus_s : ndarray
        Real averaging times ``m / fs_hz``, s.
    deviations : dict of str to Deviation
        One entry per requested kind.
    alpha : ndarray of int
        Identified power-law noise exponent of the rate (``S_y(f) ~ f^alpha``: 0 white rate noise,
        -1 flicker, -2 random walk, 2 white phase, e.g. quantisation) per tau.
    confidence : float
        Two-sided confidence of the intervals.
    mean_rate : float
        Mean of the input rate (removed before analysis; it changes no deviation).
    """

    fs_hz: float
    n_samples: int
    m: np.ndarray
    taus_s: np.ndarray
    deviations: dict[str, Deviation]
    alpha: np.ndarray
    confidence: float
    mean_rate: float

    def __getitem__(self, kind: str) -> Deviation:
        return self.deviations[kind]


# --------------------------------------------------------------------------------------------
# Reading ahead, and the first pass' sums


class _ReadAhead:
    """Reads of ``n_steps`` steps, each up to ``depth`` steps ahead of its use on a thread of its
    own (with ``threaded``, and more than one step; in line otherwise): :meth:`steps`.

    Each read writes into buffers of its own chosen by its slot (``step % slots``), so the step
    being used and those being read never share one.  Reads of the source happen on that one
    thread only, one after another, as the sources' contract asks (:class:`RateSource`: a result
    is valid until the next read).  Reading several steps ahead lets a slow read (a Parquet row
    group decoded every few chunks) overlap the sums of the quick ones around it; one step ahead,
    the sums waited for each decode.  An exception in a read is raised where its step is taken;
    a consumer that stops early waits for the reads under way and no more.
    """

    def __init__(self, n_steps: int, threaded: bool, depth: int) -> None:
        self.n_steps = int(n_steps)
        self.depth = max(1, int(depth))
        self.threaded = threaded and self.n_steps > 1
        #: how many sets of buffers the reads need
        self.slots = self.depth + 1 if self.threaded else 1

    def steps(self, fetch: Callable[[int, int], object]):
        """``fetch(step, slot)`` of every step, in order."""
        if not self.threaded:
            for step in range(self.n_steps):
                yield fetch(step, 0)
            return
        pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="allan-read")
        try:
            pending = deque(pool.submit(fetch, k, k % self.slots) for k in range(min(self.depth, self.n_steps)))
            for step in range(self.n_steps):
                got = pending.popleft().result()
                ahead = step + self.depth
                if ahead < self.n_steps:  # its slot is none of those of steps step .. ahead - 1
                    pending.append(pool.submit(fetch, ahead, ahead % self.slots))
                yield got
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


@dataclass
class _Scan:
    n: int
    chunk: int
    mean: float
    mean0: float
    delta: float
    x0_bounds: np.ndarray  # sum (y - mean0) up to each chunk boundary
    X0_bounds: np.ndarray  # cumulative sum of that phase up to each chunk boundary


def _check_chunk(y: np.ndarray, start: int, mean0: float) -> tuple[float, float]:
    """The first pass' sums of one chunk (:func:`._kernels.scan_chunk`), or the error of its
    first sample that is not finite, or of sums that overflow."""
    total, weighted = _k.scan_chunk(y, mean0)
    if not (math.isfinite(total) and math.isfinite(weighted)):
        bad_mask = ~np.isfinite(y)
        if bad_mask.any():
            bad = int(np.flatnonzero(bad_mask)[0])
            raise NonFiniteSampleError(start + bad, float(y[bad]))
        raise ValueError("the rates overflow a float64 when integrated (values near 1e308: not a rate "
                         "recording, or the wrong --units)")
    return total, weighted


def _phase_at(source: RateSource, scan: _Scan, p: int) -> tuple[float, float]:
    """Mean-removed phase ``x[p]`` and its cumulative sum ``X[p]`` (rate x samples units)."""
    c = min(p // scan.chunk, scan.x0_bounds.size - 1)
    start = c * scan.chunk
    x0 = scan.x0_bounds[c]
    X0 = scan.X0_bounds[c]
    if p > start:
        seg = np.asarray(source.read(start, p), dtype=np.float64) - scan.mean0
        xs = x0 + np.concatenate(([0.0], np.cumsum(seg)))
        X0 = X0 + float(xs[:-1].sum())
        x0 = float(xs[-1])
    return x0 - scan.delta * p, X0 - scan.delta * p * (p - 1) / 2.0


class _PhaseStream:
    """Sequential phase, about ``mean``, from position ``p`` on, made from the rate samples read
    for it (``span``, then ``advance``).

    Positions run ``0 .. N``; one more position, ``N+1``, is returned as NaN so that any misuse
    poisons the sums instead of passing unseen.
    """

    def __init__(self, n: int, mean: float, p: int, x_p: float) -> None:
        self.n, self.mean, self.start, self.p, self.x_p = n, mean, p, p, x_p

    def span(self, count: int, step: int) -> tuple[int, int]:
        """The samples to read for the ``step``-th ``count`` phase points (from position
        ``start + step count``): a function of the step alone, for a reader ahead of ``advance``."""
        p = self.start + step * count
        return min(p, self.n), min(p + count, self.n)

    def advance(self, y: np.ndarray, count: int, out: np.ndarray) -> np.ndarray:
        """Phase at ``p .. p+count-1`` (fewer at the end) from the samples of :meth:`span`,
        written into ``out``."""
        p = self.p
        k = max(0, min(p + count, self.n + 2) - p)
        if k == 0:
            return out[:0]
        self.x_p = _k.phase_chunk(y, self.mean, self.x_p, out[:k])
        self.p = p + k
        return out[:k]


def _n_terms(kind: str, n: int, m: int) -> int:
    if kind == "oadev":
        return n + 1 - 2 * m
    if kind == "adev":
        return (n - 2 * m) // m + 1
    if kind == "ohdev":
        return n + 1 - 3 * m
    if kind == "hdev":
        return (n - 3 * m) // m + 1
    if kind == "mdev":
        return n + 2 - 3 * m
    raise ValueError(kind)


_FAMILY_CODE = {"d2": _k.D2, "d3": _k.D3, "mod": _k.MOD}
_FAMILY_KINDS = {"d2": ("oadev", "adev"), "d3": ("ohdev", "hdev"), "mod": ("mdev",)}


@dataclass
class _Job:
    """Sums of squared differences for one averaging factor and one difference family."""

    m: int
    family: str  # "d2" (adev/oadev), "d3" (hdev/ohdev), "mod" (mdev)
    count: int  # number of overlapping terms (start indices 0..count-1)
    strided: bool = False  # also sum the non-overlapping subset (ADEV, HDEV)
    next_i: int = 0
    sum_all: float = 0.0
    sum_strided: float = 0.0
    wsum: float = math.nan  # running window sum of a modified job

    @property
    def span(self) -> int:
        """Phase positions past a start that its term reads."""
        return (2 if self.family == "d2" else 3) * self.m

    @property
    def done(self) -> bool:
        return self.next_i >= self.count


def _window_pass(jobs: list[_Job], wx: np.ndarray, b0: int, b_end: int) -> None:
    """Advance every window job over the starts whose whole term lies in ``[b0, b_end)``."""
    live = []
    for job in jobs:
        if job.done:
            continue
        hi = min(job.count, b_end - job.span)
        if hi > job.next_i:
            live.append((job, hi))
    if not live:
        return
    ms = np.array([j.m for j, _ in live], dtype=np.int64)
    fams = np.array([_FAMILY_CODE[j.family] for j, _ in live], dtype=np.int64)
    los = np.array([j.next_i for j, _ in live], dtype=np.int64)
    his = np.array([hi for _, hi in live], dtype=np.int64)
    strided = np.array([j.strided for j, _ in live], dtype=np.bool_)
    wsum = np.array([j.wsum for j, _ in live])
    out_all = np.zeros(len(live))
    out_str = np.zeros(len(live))
    _k.window_sums(wx, b0, ms, fams, los, his, strided, wsum, _BLOCK, out_all, out_str)
    for idx, (job, hi) in enumerate(live):
        job.sum_all += out_all[idx]
        job.sum_strided += out_str[idx]
        job.wsum = float(wsum[idx])
        job.next_i = hi


def _initial_window_sum(source: RateSource, scan: _Scan, m: int) -> float:
    """Sum of the first ``m`` second differences, ``X_3m - 3 X_2m + 3 X_m - X_0``."""
    X = [_phase_at(source, scan, k * m)[1] for k in range(4)]
    return (X[3] - X[0]) - 3.0 * (X[2] - X[1])


def analyse_source(
    source: RateSource,
    *,
    fs_hz: float,
    taus: str | Sequence[float] = "octave",
    kinds: Sequence[str] = ("oadev",),
    confidence: float = DEFAULT_CONFIDENCE,
    chunk: int = 1 << 18,
    window_span: int = 1 << 22,
    progress: Callable[[int], None] | None = None,
    threads: int = 2,
    on_chunk: Callable[[np.ndarray, int], None] | None = None,
) -> AllanResult:
    """Allan-family deviations of a rate record with bounded memory.

    Parameters
    ----------
    source : RateSource
        The rate samples (any unit; results are in the same unit).
    fs_hz : float
        Sampling rate, Hz.
    taus : str or sequence of float
        Tau grid: ``"octave"``, ``"decade"``, ``"Nperdecade"`` or taus in seconds
        (see :func:`~gyrocompass.core.allan.taus.averaging_factors`).
    kinds : sequence of str
        Any of :data:`KINDS`.
    confidence : float
        Two-sided confidence of the chi-square intervals, in (0, 1).
    chunk : int
        Samples read per step.
    window_span : int
        Longest term span (samples) served from the in-memory window; longer ones use extra
        sequential readers.  The window takes about ``16 * window_span`` bytes.
    progress : callable, optional
        Called with the number of samples just processed (both passes, so ``2 N`` in all).
    threads : int
        1 or 2: with 2, each pass reads the record on a thread of its own, a few chunks ahead of
        its sums (the source is still read by one thread at a time).  The result does not depend
        on it.
    on_chunk : callable, optional
        Called with every chunk of the first pass and its first sample's index, in order (on
        the calling thread): a second consumer of the samples (the screening) that then needs no
        pass of its own.

    Returns
    -------
    AllanResult

    Raises
    ------
    ValueError
        For an unknown kind, a bad ``fs_hz`` or ``confidence``, too few samples, or a non-finite
        sample (:class:`NonFiniteSampleError`, naming its index).
    """
    kinds = tuple(dict.fromkeys(k.lower() for k in kinds))
    unknown = [k for k in kinds if k not in KINDS]
    if unknown or not kinds:
        raise ValueError(f"deviation={','.join(unknown) or '(none)'} is unknown; allowed: {','.join(KINDS)}")
    requested = kinds
    # tdev comes from mdev, totdev's EDF from the Allan noise identification: computed after
    kinds = tuple(dict.fromkeys([*(k for k in kinds if k not in ("tdev", "totdev")),
                                 *(["mdev"] if "tdev" in kinds else []), *(["oadev"] if "totdev" in kinds else [])]))
    if "totdev" in requested and int(source.n_samples) > TOTDEV_MAX_SAMPLES:
        raise ValueError(f"totdev needs the record in memory: {int(source.n_samples)} samples is more than "
                         f"{TOTDEV_MAX_SAMPLES}; leave totdev out")
    if not (isinstance(fs_hz, (int, float)) and math.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"fs_hz={fs_hz} must be a finite rate > 0 Hz")
    if not (0.0 < confidence < 1.0):
        raise ValueError(f"confidence={confidence} must lie in (0, 1)")
    n = int(source.n_samples)
    min_order = min(KIND_ORDER[k] for k in kinds)
    ms = [int(m) for m in averaging_factors(taus, n_samples=n, fs_hz=fs_hz, order=min_order)]

    jobs: list[_Job] = []
    for m in ms:
        for fam, fam_kinds in _FAMILY_KINDS.items():
            if not any(k in kinds for k in fam_kinds):
                continue
            if m > max_averaging_factor(n, 3 if fam == "d3" else 2):
                continue
            jobs.append(
                _Job(
                    m=m,
                    family=fam,
                    count=_n_terms(fam_kinds[0], n, m),
                    strided=fam != "mod" and fam_kinds[-1] in kinds,
                )
            )
    window_jobs = [j for j in jobs if j.span <= window_span]
    # the lags too long for the window: second and third differences as chains in the first
    # pass, the modified variance's window sums in a second pass
    chain_jobs = [j for j in jobs if j.span > window_span and j.family != "mod"]
    stream_jobs = [j for j in jobs if j.span > window_span and j.family == "mod"]
    noise_ids = [_NoiseIdPoints(m, n) for m in ms]
    threaded = threads >= 2

    first_progress = progress
    if progress is not None and not stream_jobs:  # one pass: it reports both passes' counts
        def first_progress(k: int) -> None:
            progress(2 * k)
    scan = _first_pass(source, n, chunk, window_jobs, chain_jobs, noise_ids, threaded, first_progress, on_chunk)
    if stream_jobs:
        _second_pass(source, scan, chunk, stream_jobs, threaded, progress)

    # ---- assemble
    alpha_adev, alpha_hdev = _identify_noise(noise_ids, hadamard=any(KIND_ORDER[k] == 3 for k in kinds))
    deviations: dict[str, Deviation] = {}
    by_key = {(j.m, j.family): j for j in jobs}
    for kind in kinds:
        fam = next(f for f, ks in _FAMILY_KINDS.items() if kind in ks)
        order = KIND_ORDER[kind]
        values = np.full(len(ms), np.nan)
        lo_ci = np.full(len(ms), np.nan)
        hi_ci = np.full(len(ms), np.nan)
        edfs = np.full(len(ms), np.nan)
        counts = np.zeros(len(ms), dtype=np.int64)
        for idx, m in enumerate(ms):
            found = by_key.get((m, fam))
            if found is None:
                continue
            job = found
            strided = kind in ("adev", "hdev")
            count = _n_terms(kind, n, m)
            total = job.sum_strided if strided else job.sum_all
            if count < 1:
                continue
            if fam == "d2":
                var = total / (2.0 * m * m * count)
            elif fam == "d3":
                var = total / (6.0 * m * m * count)
            else:
                var = total / (2.0 * float(m) ** 4 * count)
            values[idx] = math.sqrt(max(var, 0.0))
            counts[idx] = count
            alpha = alpha_hdev[idx] if order == 3 else alpha_adev[idx]
            edf = _ci.edf_greenhall(
                alpha=alpha,
                d=order,
                m=m,
                n_phase=n + 1,
                overlapping=not strided,
                modified=kind == "mdev",
            )
            edfs[idx] = edf
            lo_ci[idx], hi_ci[idx] = _ci.deviation_interval(values[idx], edf, confidence)
        deviations[kind] = Deviation(kind, values, lo_ci, hi_ci, edfs, counts)

    taus_s = np.asarray(ms, dtype=float) / fs_hz
    if "tdev" in requested:  # NIST SP 1065 eq. (16): TDEV = tau MDEV / sqrt(3), same EDF
        md = deviations["mdev"]
        f = taus_s / math.sqrt(3.0)
        deviations["tdev"] = Deviation("tdev", md.value * f, md.ci_low * f, md.ci_high * f, md.edf, md.n_terms)
    if "totdev" in requested:
        from gyrocompass.core.allan.total import totdev_edf, totdev_values

        tv = totdev_values(source.read(0, n), fs_hz, ms)
        oa = deviations["oadev"]
        t_edf = np.array([totdev_edf(alpha_adev[i], ms[i], n, float(oa.edf[i])) if np.isfinite(tv[i]) else np.nan
                          for i in range(len(ms))])
        lo_t, hi_t = np.full(len(ms), np.nan), np.full(len(ms), np.nan)
        for i in range(len(ms)):
            if np.isfinite(tv[i]) and np.isfinite(t_edf[i]):
                lo_t[i], hi_t[i] = _ci.deviation_interval(float(tv[i]), float(t_edf[i]), confidence)
        deviations["totdev"] = Deviation("totdev", tv, lo_t, hi_t, t_edf, np.where(np.isfinite(tv), n - 1, 0))
    deviations = {k: deviations[k] for k in dict.fromkeys([*requested, *kinds]) if k in deviations}

    return AllanResult(
        fs_hz=float(fs_hz),
        n_samples=n,
        m=np.asarray(ms, dtype=np.int64),
        taus_s=taus_s,
        deviations=deviations,
        alpha=np.asarray(alpha_adev, dtype=np.int64),
        confidence=float(confidence),
        mean_rate=scan.mean,
    )


def _first_pass(source, n, chunk, window_jobs, chain_jobs, noise_ids, threaded, progress, on_chunk) -> _Scan:
    """The scan (finite samples, the mean, the phase at chunk boundaries) and, in the same
    pass, every window job, every chain job and the noise identification's points, the window's
    from the phase about the first chunk's mean.  The reading thread also checks each chunk and
    advances the chains; this thread hands each chunk to ``on_chunk``, in order, before the
    window sees it (the two threads' shares of the work about equal)."""
    first = np.array(source.read(0, min(chunk, n)), dtype=np.float64)  # a copy: the next read reuses the buffer
    with np.errstate(over="ignore", invalid="ignore"):  # (a sample that is not finite is named by its chunk's check)
        mean0 = float(first.mean()) if first.size else 0.0
    n_chunks = -(-n // chunk)
    reads = _ReadAhead(n_chunks, threaded, _FIRST_PASS_DEPTH)
    bufs = [np.empty(chunk) for _ in range(reads.slots)]  # (a source's own buffer is reused by its next read)
    chains = _Chains(chain_jobs, source, n, chunk, mean0, bufs[0]) if chain_jobs else None

    def fetch(c: int, slot: int):
        start = c * chunk
        y = first if c == 0 else read_into(source, start, min(start + chunk, n), bufs[slot])
        sums = _check_chunk(y, start, mean0)
        if chains is not None:
            chains.step(y, start)
        return y, sums

    x0_b = np.zeros(n_chunks + 1)
    X0_b = np.zeros(n_chunks + 1)
    x_run = 0.0
    X_run = 0.0
    keep = max((j.span for j in window_jobs), default=0) + 1
    cap = 2 * keep + chunk + 2  # (the last chunk brings the last phase point and a NaN past it)
    wx = np.empty(cap) if window_jobs else np.empty(chunk + 2)
    b0 = 0  # position of wx[0]
    b_len = 0
    x_w = 0.0  # the window's phase (about mean0) at the next position
    steps = reads.steps(fetch)
    try:
        for c, (y, (total, weighted)) in enumerate(steps):
            start = c * chunk
            # A chunk's increments give the sum of its phase values with no cumsum (scan_chunk):
            # sum_{t<L} x[start+t] = L x[start] + sum_t (L-1-t) z_t.
            X_run += y.size * x_run + weighted
            x_run += total
            x0_b[c + 1] = x_run
            X0_b[c + 1] = X_run
            if on_chunk is not None:
                on_chunk(y, start)
            k = y.size + (2 if start + y.size == n else 0)
            if window_jobs:
                if b_len + k > cap:
                    lo = min((j.next_i for j in window_jobs if not j.done), default=b0 + b_len)
                    lo = max(b0, min(lo, b0 + b_len))
                    keep_len = b0 + b_len - lo
                    wx[:keep_len] = wx[lo - b0 : lo - b0 + keep_len]
                    b0, b_len = lo, keep_len
                xs = wx[b_len : b_len + k]
            else:
                xs = wx[:k]
            x_w = _k.phase_chunk(y, mean0, x_w, xs)
            if window_jobs:
                b_len += k
                _window_pass(window_jobs, wx, b0, b0 + b_len)
            for nid in noise_ids:  # (bin means about another mean: the identification removes a trend)
                nid.collect(xs, start)
            if progress is not None:
                progress(y.size)
    finally:
        steps.close()
    if chains is not None:
        chains.finish()
    delta = x_run / n if n else 0.0
    return _Scan(n, chunk, mean0 + delta, mean0, delta, x0_b, X0_b)


class _Chains:
    """The long lags' second and third differences, served in the first pass from the rates at
    their lags (:func:`._kernels.chain_sums`): a term follows from the one before it by a
    difference of rates, so these lags need no phase, no window and no second pass.

    Each job's first term comes from the phase about ``mean0`` at its lags, summed before the
    pass from the samples up to the longest job's span (a third of the record at most, for the
    default taus); each step then reads the rates ``m``, ``2m`` (``3m``) samples ahead of the
    pass' chunk, on the pass' reading thread.
    """

    def __init__(self, jobs: list[_Job], source: RateSource, n: int, chunk: int, mean0: float, buf: np.ndarray) -> None:
        self.jobs, self.source, self.n = jobs, source, n
        lags = [[k * j.m for k in range(1, 3 if j.family == "d2" else 4)] for j in jobs]
        self.offsets = sorted({o for ls in lags for o in ls})
        row = {o: i for i, o in enumerate(self.offsets)}
        self.ms = np.array([j.m for j in jobs], dtype=np.int64)
        self.fams = np.array([_FAMILY_CODE[j.family] for j in jobs], dtype=np.int64)
        self.k1, self.k2, self.k3 = (np.array([row[ls[min(k, len(ls) - 1)]] for ls in lags], dtype=np.int64)
                                     for k in range(3))
        self.counts = np.array([j.count for j in jobs], dtype=np.int64)
        self.strided = np.array([j.strided for j in jobs], dtype=np.bool_)
        self.next_s = np.zeros(len(jobs), dtype=np.int64)
        self.out_all = np.zeros(len(jobs))
        self.out_str = np.zeros(len(jobs))
        self.ys = np.empty((len(self.offsets), chunk))
        x = _phases_about(source, mean0, [o for ls in lags for o in ls], buf)
        self.d = np.array([x[2 * j.m] - 2.0 * x[j.m] if j.family == "d2" else x[3 * j.m] - 3.0 * x[2 * j.m] + 3.0 * x[j.m]
                           for j in jobs])

    def step(self, y: np.ndarray, g: int) -> None:
        """Every job's starts ``g .. g+len(y)-1``, ``y`` the rates from ``g``."""
        n = self.n
        for k, o in enumerate(self.offsets):
            read_into(self.source, min(g + o, n), min(g + o + y.size, n), self.ys[k])  # (no job reads past the end)
        _k.chain_sums(y, self.ys, g, self.fams, self.ms, self.k1, self.k2, self.k3, self.counts, self.strided,
                      self.d, self.next_s, self.out_all, self.out_str)

    def finish(self) -> None:
        for idx, job in enumerate(self.jobs):
            job.sum_all = float(self.out_all[idx])
            job.sum_strided = float(self.out_str[idx])
            job.next_i = job.count


def _phases_about(source: RateSource, mean0: float, positions: list[int], buf: np.ndarray) -> dict[int, float]:
    """``sum_{i<p} (y_i - mean0)`` at each of ``positions``, from one read of the samples before
    the last of them, ``buf`` the reads' buffer."""
    out: dict[int, float] = {0: 0.0}
    acc = 0.0
    pos = 0
    for p in sorted(set(positions)):
        while pos < p:
            end = min(p, pos + buf.size)
            acc += _k.scan_chunk(read_into(source, pos, end, buf), mean0)[0]
            pos = end
        out[p] = acc
    return out


def _second_pass(source, scan: _Scan, chunk: int, stream_jobs: list[_Job], threaded: bool, progress) -> None:
    """The lags too long for the window: the main reader and readers ``m``, ``2m``, ``3m``
    ahead of it, all from the phase about the record's mean."""
    n = scan.n
    for job in stream_jobs:
        if job.family == "mod":
            job.wsum = _initial_window_sum(source, scan, job.m)
    offsets = [0, *sorted({k * j.m for j in stream_jobs for k in range(1, 4 if j.family != "d2" else 3)})]
    streams = [_PhaseStream(n, scan.mean, o, _phase_at(source, scan, o)[0] if o > 0 else 0.0) for o in offsets]
    n_steps = -(-max(j.count for j in stream_jobs) // chunk)
    reads = _ReadAhead(n_steps, threaded, _SECOND_PASS_DEPTH)
    raw = [[np.empty(chunk) for _ in offsets] for _ in range(reads.slots)]
    # The reading thread also integrates the main reader's phase and the farthest one's (a third
    # of the phase's samples: its reads and theirs weigh about what the other phases and the sums
    # weigh on this thread); each stream is integrated by one thread only, in order.
    on_reader = {0, offsets[-1]} if reads.threaded else set()
    phase_slots = [{o: np.empty(chunk) for o in on_reader} for _ in range(reads.slots)]
    phase = {o: np.empty(chunk) for o in offsets if o not in on_reader}

    def fetch(step: int, slot: int) -> list[np.ndarray]:
        out = []
        for o, st, buf in zip(offsets, streams, raw[slot]):
            lo, hi = st.span(chunk, step)
            y = read_into(source, lo, hi, buf)  # (the next read reuses the source's own buffer)
            out.append(st.advance(y, chunk, phase_slots[slot][o]) if o in on_reader else y)
        return out

    reported = 0
    steps = reads.steps(fetch)
    try:
        for step, ys in enumerate(steps):
            g = step * chunk
            ahead = {o: y if o in on_reader else st.advance(y, chunk, phase[o]) for o, st, y in zip(offsets, streams, ys)}
            xs = ahead[0]
            empty = xs[:0]
            for job in stream_jobs:
                if job.done:
                    continue
                nt = min(job.count, g + xs.size) - g
                parts = [xs] + [ahead[i * job.m] for i in range(1, 4 if job.family != "d2" else 3)]
                x3 = parts[3] if len(parts) > 3 else empty
                s, ss, w = _k.stream_sums(
                    parts[0], parts[1], parts[2], x3, nt, _FAMILY_CODE[job.family], job.m, g, job.strided, job.wsum
                )
                job.sum_all += s
                job.sum_strided += ss
                job.wsum = w
                job.next_i = g + nt
            if progress is not None:
                done = max(0, min(xs.size, n - g))
                progress(done)
                reported += done
    finally:
        steps.close()
    if progress is not None and reported < n:
        progress(n - reported)  # the record's tail, which no long lag reads


class _NoiseIdPoints:
    """Collects the phase at bin edges ``k m`` for a contiguous run of bins.

    Bin means follow as ``(x[(k+1)m] - x[km]) / m``.  Up to :data:`NOISE_ID_MAX_BINS` bins from
    the middle of the record are kept (the identification needs about 30; more only steadies it).
    """

    def __init__(self, m: int, n: int) -> None:
        self.m = m
        n_bins = n // m
        self.k = min(n_bins, NOISE_ID_MAX_BINS)
        self.k0 = (n_bins - self.k) // 2
        self.first = self.k0 * m
        self.last = (self.k0 + self.k) * m  # inclusive
        self.parts: list[np.ndarray] = []

    def collect(self, xs: np.ndarray, g: int) -> None:
        lo = max(g, self.first)
        hi = min(g + xs.size - 1, self.last)
        if hi < lo:
            return
        start = lo + (-(lo - self.first)) % self.m
        if start > hi:
            return
        self.parts.append(xs[start - g : hi - g + 1 : self.m].copy())  # xs is a reused buffer

    def bin_means(self) -> np.ndarray:
        if not self.parts:
            return np.empty(0)
        edges = np.concatenate(self.parts)
        return np.diff(edges) / self.m


def _identify_noise(points: list[_NoiseIdPoints], hadamard: bool = True) -> tuple[list[int], list[int]]:
    """Noise exponent per tau from the lag-1 autocorrelation of bin means, for the Allan family
    and (with ``hadamard``; zeros otherwise) for the Hadamard family.

    Where fewer than 30 bins remain, the exponent of the next shorter identifiable tau is carried
    forward (white rate noise, alpha = 0, if none).  The exponent never rises with tau: in the
    power-law model the noise that dominates at a longer tau has the steeper spectrum, so a rise
    is a misidentification, and one that costs coverage (white rate noise read as flicker phase
    at 62 bins in about 10 % of records, with an EDF 20 times too large: the interval then held
    the truth one time in three).  Keeping the shorter tau's exponent is the conservative side:
    Greenhall's EDF falls with alpha (for every deviation offered here; by at most 1 % the other
    way for modified Hadamard between alpha 0 and -2).
    """
    out2: list[int] = []
    out3: list[int] = []
    last2: int | None = None
    last3: int | None = None
    for pts in points:
        means = pts.bin_means()
        if means.size >= _ci.NOISE_ID_MIN_POINTS:
            a2 = _ci.identify_alpha(means, dmax=2)
            a3 = _ci.identify_alpha(means, dmax=3) if hadamard else 0
            last2 = a2 if last2 is None else min(a2, last2)
            last3 = a3 if last3 is None else min(a3, last3)
        out2.append(0 if last2 is None else last2)
        out3.append(0 if last3 is None else last3)
    return out2, out3


def allan_deviation(
    data,
    *,
    fs_hz: float,
    taus: str | Sequence[float] = "octave",
    kinds: Sequence[str] = ("oadev",),
    confidence: float = DEFAULT_CONFIDENCE,
    data_type: str = "rate",
) -> AllanResult:
    """Allan-family deviations of an in-memory record.

    Parameters
    ----------
    data : array_like, shape (N,)
        Rate samples (``data_type="rate"``, the default for gyro data) or phase, i.e. integrated
        angle (``data_type="phase"``, converted to rate by differencing: ``(x[k+1]-x[k]) * fs``).
    fs_hz : float
        Sampling rate, Hz.
    taus, kinds, confidence
        As in :func:`analyse_source`.

    Returns
    -------
    AllanResult
        Deviations in the unit of the rate (phase unit per second for phase input).
    """
    arr = np.asarray(data, dtype=np.float64)
    if data_type == "phase":
        arr = np.diff(arr) * fs_hz
    elif data_type != "rate":
        raise ValueError(f"data_type={data_type!r} must be 'rate' or 'phase'")
    return analyse_source(ArraySource(arr), fs_hz=fs_hz, taus=taus, kinds=kinds, confidence=confidence)
