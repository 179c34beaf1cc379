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
(:class:`_ReadAhead`; no source is ever read from two threads at once).  It checks every sample
is finite, takes the mean, and serves every lag short enough for a sliding window of the phase
(all but a few of the longest) as it goes; that phase is taken about the mean of the first
chunk, since the record's mean is not known yet (the phase of a constant rate is a straight
line, which has no second or third difference: the deviations do not depend on the choice; it
only keeps the phase small).  The sums run in compiled loops (:mod:`._kernels`) that serve every
tau from each cache-sized block of the phase; the modified variance keeps a running sum of ``m``
second differences, slid one start at a time, its first from the identity
``sum_{i=j}^{j+m-1} (x_{i+2m} - 2x_{i+m} + x_i) = X_{j+3m} - 3X_{j+2m} + 3X_{j+m} - X_j`` with ``X``
the cumulative sum of the phase.

The longest lags need no phase.  With ``x_{k+1} - x_k = y_k``, a second difference follows from
the one before it, ``d_{i+1} = d_i + y_{i+2m} - 2 y_{i+m} + y_i``, a third difference by
``y_{i+3m} - 3 y_{i+2m} + 3 y_{i+m} - y_i``, and the modified variance's window sum slides by
``u_i = d_{i+m} - d_i``, which itself moves by that third-difference increment.  So the reading
thread carries these chains along (:class:`_Chains`): a start is served at the step whose chunk
holds its last rate, from the rates ``m``, ``2m`` (``3m``) samples back, read again; a chain
starts from its first term, which the phase at ``0, m, 2m (, 3m)`` gives once the pass is there.
Written as differences of rates, an increment rounds at the rates' spread, not at their level.
Memory is bounded by the window (about 70 MB by default) whatever the record length; nothing
holds the whole record.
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

#: Chunks read ahead of the sums (a Parquet row group of 2**20 samples is four chunks: its decode
#: overlaps the sums of the chunks before it): 2 MB a chunk.
_READ_DEPTH = 4

#: Most bytes the chains' rows take (the rates read back for the long lags, a chunk of them per
#: lag): a fine grid has hundreds of long lags, whose rows are then read and served in parts of a
#: chunk (``100perdecade`` at 1e8 samples: 619 taus, 360 lags read back).
_CHAIN_ROWS_BYTES = 32 << 20

#: Bins collected per tau for noise identification (lag-1 autocorrelation), and the most bytes
#: all taus' bins take: a fine grid collects fewer a tau (``100perdecade``, 619 taus: 6777 each;
#: the identification needs 30).
NOISE_ID_MAX_BINS = 1 << 16
_NOISE_ID_BYTES = 32 << 20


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
# Reading ahead, and the pass' sums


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


def prepare_compiled_loops() -> None:
    """Set up the compiled loops now, not at the analysis' first step: numba loads its
    registries (and scipy.linalg) at the first call of any compiled function, about 0.3 s."""
    _k.scan_chunk(np.zeros(1), 0.0)


def _check_chunk(y: np.ndarray, start: int, mean0: float) -> tuple[float, float]:
    """The pass' sums of one chunk (:func:`._kernels.scan_chunk`), or the error of its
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
        Longest term span (samples) served from the in-memory window; longer ones are chains
        of rate differences, each a read of the record ``m``, ``2m`` (``3m``) samples behind the
        pass.  The window takes about ``16 * window_span`` bytes.
    progress : callable, optional
        Called with the number of samples just processed (``N`` in all).
    threads : int
        1 or 2: with 2, the pass reads the record on a thread of its own, a few chunks ahead of
        its sums, which also carries the chains (the source is still read by one thread at a
        time).  The result does not depend on it.
    on_chunk : callable, optional
        Called with every chunk of the pass and its first sample's index, in order (on the
        calling thread): a second consumer of the samples (the screening) that then needs no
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
    chain_jobs = [j for j in jobs if j.span > window_span]  # the lags too long for the window
    bins = max(_ci.NOISE_ID_MIN_POINTS + 1, min(NOISE_ID_MAX_BINS, _NOISE_ID_BYTES // (8 * max(1, len(ms)))))
    noise_ids = [_NoiseIdPoints(m, n, bins) for m in ms]
    mean = _pass(source, n, chunk, window_jobs, chain_jobs, noise_ids, threads >= 2, progress, on_chunk)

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
        mean_rate=mean,
    )


def _pass(source, n, chunk, window_jobs, chain_jobs, noise_ids, threaded, progress, on_chunk) -> float:
    """The pass over the record (module notes): checks every sample is finite, serves every
    window job, every chain job and the noise identification's points; returns the record's mean.

    The window's phase is taken about the first chunk's mean.  The reading thread checks each
    chunk and advances the chains; this thread hands each chunk to ``on_chunk``, in order, before
    the window sees it (the two threads' shares of the work about equal)."""
    first = np.array(source.read(0, min(chunk, n)), dtype=np.float64)  # a copy: the next read reuses the buffer
    with np.errstate(over="ignore", invalid="ignore"):  # (a sample that is not finite is named by its chunk's check)
        mean0 = float(first.mean()) if first.size else 0.0
    n_chunks = -(-n // chunk)
    reads = _ReadAhead(n_chunks, threaded, _READ_DEPTH)
    bufs = [np.empty(chunk) for _ in range(reads.slots)]  # (a source's own buffer is reused by its next read)
    chains = _Chains(chain_jobs, source, n, chunk, mean0) if chain_jobs else None

    def fetch(c: int, slot: int):
        start = c * chunk
        y = first if c == 0 else read_into(source, start, min(start + chunk, n), bufs[slot])
        total, weighted = _check_chunk(y, start, mean0)
        if chains is not None:
            chains.step(y, start, total, weighted)
        return y, total

    x_run = 0.0  # the phase about mean0 at the chunk's start
    keep = max((j.span for j in window_jobs), default=0) + 1
    cap = 2 * keep + chunk + 2  # (the last chunk brings the last phase point and a NaN past it)
    wx = np.empty(cap) if window_jobs else np.empty(chunk + 2)
    b0 = 0  # position of wx[0]
    b_len = 0
    x_w = 0.0  # the window's phase (about mean0) at the next position
    steps = reads.steps(fetch)
    try:
        for c, (y, total) in enumerate(steps):
            start = c * chunk
            x_run += total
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
    return mean0 + (x_run / n if n else 0.0)


class _Chains:
    """The lags too long for the window, served from the rates at their lags
    (:func:`._kernels.chain_sums`, module notes): a start's term is taken at the step whose chunk
    holds the start's last rate, and the rates before it, ``m``, ``2m`` (``3m``) samples back,
    are read again, on the pass' reading thread.

    A job's first term (and a modified job's first slide) comes from the phase about ``mean0``
    and its cumulative sum at ``0, m, 2m (, 3m)``, which this object keeps from the chunks' sums
    as they pass; the job starts at the step that brings its span's end.
    """

    def __init__(self, jobs: list[_Job], source: RateSource, n: int, chunk: int, mean0: float) -> None:
        self.jobs, self.source, self.n, self.mean0 = jobs, source, n, mean0
        n_lags = [j.span // j.m for j in jobs]  # rates a start reads before its last one
        lags_back = [[j.span - k * j.m for k in range(K)] for j, K in zip(jobs, n_lags)]
        self.offsets = sorted({o for ls in lags_back for o in ls})
        row = {o: i for i, o in enumerate(self.offsets)}
        self.rows = np.zeros((len(jobs), 3), dtype=np.int64)
        for idx, ls in enumerate(lags_back):
            self.rows[idx, : len(ls)] = [row[o] for o in ls]
        self.part = max(1, min(chunk, _CHAIN_ROWS_BYTES // (8 * len(self.offsets))))  # starts a kernel call serves
        self.ys = np.empty((len(self.offsets), self.part))
        self.ms = np.array([j.m for j in jobs], dtype=np.int64)
        self.spans = np.array([j.span for j in jobs], dtype=np.int64)
        self.fams = np.array([_FAMILY_CODE[j.family] for j in jobs], dtype=np.int64)
        self.counts = np.array([j.count for j in jobs], dtype=np.int64)
        self.strided = np.array([j.strided for j in jobs], dtype=np.bool_)
        self.d = np.zeros(len(jobs))
        self.u = np.zeros(len(jobs))
        self.next_i = np.zeros(len(jobs), dtype=np.int64)
        self.next_s = np.zeros(len(jobs), dtype=np.int64)
        self.out_all = np.zeros(len(jobs))
        self.out_str = np.zeros(len(jobs))
        self.waiting = deque(sorted(range(len(jobs)), key=lambda i: jobs[i].span))  # first term not known yet
        self.wanted = deque(sorted({k * j.m for j, K in zip(jobs, n_lags) for k in range(1, K + 1)}))
        self.x = {0: 0.0}  # phase about mean0 at the wanted positions passed so far
        self.X = {0: 0.0}  # its cumulative sum, sum_{q<p} x_q
        self.x_run = 0.0
        self.X_run = 0.0

    def step(self, y: np.ndarray, g: int, total: float, weighted: float) -> None:
        """The chunk ``y`` of the rates from ``g``, in order, with its sums (:func:`_check_chunk`)."""
        L = y.size
        while self.wanted and self.wanted[0] <= g + L:  # (positions in order: each in this chunk or a later one)
            p = self.wanted.popleft()
            t, w = (total, weighted) if p == g + L else _k.scan_chunk(y[: p - g], self.mean0)
            self.x[p] = self.x_run + t
            self.X[p] = self.X_run + (p - g) * self.x_run + w
        self.X_run += L * self.x_run + weighted
        self.x_run += total
        while self.waiting and self.spans[self.waiting[0]] <= g + L:
            idx = self.waiting.popleft()
            m, fam = int(self.ms[idx]), self.jobs[idx].family
            x, X = self.x, self.X
            if fam == "d2":
                self.d[idx] = (x[2 * m] - x[m]) - (x[m] - x[0])
            else:
                third = (x[3 * m] - x[0]) - 3.0 * (x[2 * m] - x[m])
                if fam == "d3":
                    self.d[idx] = third
                else:  # the first window sum (module notes) and its first slide
                    self.d[idx] = (X[3 * m] - X[0]) - 3.0 * (X[2 * m] - X[m])
                    self.u[idx] = third
        n = self.n
        for a in range(0, L, self.part):
            b = min(L, a + self.part)
            ga = g + a
            for k, o in enumerate(self.offsets):  # the rates o samples back (none before the record)
                lo, hi = max(0, ga - o), min(n, ga - o + (b - a))
                if hi > lo:
                    read_into(self.source, lo, hi, self.ys[k, lo - (ga - o):])
            _k.chain_sums(y[a:b], self.ys, ga, self.fams, self.ms, self.spans, self.rows, self.counts, self.strided,
                          self.d, self.u, self.next_i, self.next_s, self.out_all, self.out_str, g + b == n)

    def finish(self) -> None:
        for idx, job in enumerate(self.jobs):
            job.sum_all = float(self.out_all[idx])
            job.sum_strided = float(self.out_str[idx])
            job.next_i = int(self.next_i[idx])


class _NoiseIdPoints:
    """Collects the phase at bin edges ``k m`` for a contiguous run of bins.

    Bin means follow as ``(x[(k+1)m] - x[km]) / m``.  Up to ``max_bins`` bins from the middle of
    the record are kept (the identification needs about 30; more only steadies it).
    """

    def __init__(self, m: int, n: int, max_bins: int = NOISE_ID_MAX_BINS) -> None:
        self.m = m
        n_bins = n // m
        self.k = min(n_bins, max_bins)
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
