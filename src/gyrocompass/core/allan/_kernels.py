"""Compiled inner loops of the Allan engine (numba, no GIL).

Each loop reads the phase once per cache-sized block and serves every averaging factor from it,
so a pass over the record costs one trip through memory instead of one per tau.  The loops are
plain sums of squared phase differences; the estimators and their normalisation live in
:mod:`gyrocompass.core.allan.deviations`.

Families: 0 = second difference (ADEV, OADEV), 1 = third difference (HDEV, OHDEV),
2 = second difference summed over ``m`` adjacent starts (MDEV), kept as a running window sum.

The longest lags' second and third differences are served from the rates instead of the phase
(:func:`chain_sums`): each term follows from the one before it by a difference of rates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

D2, D3, MOD = 0, 1, 2


@njit(cache=True, nogil=True)
def phase_chunk(y, mean, x_start, out):
    """``out[t] = x_start + sum_{i<t} (y_i - mean)`` for t = 0..len(out)-1; returns the next x.

    ``len(out)`` may exceed ``len(y)`` by one at the end of a record (the last phase point) and
    by two (a NaN placeholder past it).
    """
    acc = x_start
    n = y.size
    for t in range(out.size):
        out[t] = acc
        if t < n:
            acc += y[t] - mean
        elif t > n:
            out[t] = np.nan
    return acc


# Reassociation lets the sums vectorise; NaN and inf still propagate (no 'nnan'/'ninf').
_FAST = {"reassoc", "contract", "nsz", "arcp"}


@njit(cache=True, nogil=True, fastmath=_FAST)
def scan_chunk(y, mean0):
    """The first pass' sums of a chunk of ``L`` samples: ``sum_t z_t`` and ``sum_t (L-1-t) z_t``,
    ``z = y - mean0`` (the phase's increase over the chunk, and the sum of its phase values less
    ``L`` times its first one); not finite where a sample is not, or where they overflow."""
    n = y.size
    total = 0.0
    weighted = 0.0
    for t in range(n):
        z = y[t] - mean0
        total += z
        weighted += (n - 1 - t) * z
    return total, weighted


@njit(cache=True, nogil=True, fastmath=_FAST)
def _sum_d2(x0, x1, x2):
    s = 0.0
    for t in range(x0.size):
        d = x2[t] - 2.0 * x1[t] + x0[t]
        s += d * d
    return s


@njit(cache=True, nogil=True, fastmath=_FAST)
def _sum_d3(x0, x1, x2, x3):
    s = 0.0
    for t in range(x0.size):
        d = (x3[t] - x0[t]) - 3.0 * (x2[t] - x1[t])
        s += d * d
    return s


@njit(cache=True, nogil=True)
def _sum_mod(x0, x1, x2, x3, w):
    """Squares of the running window sum ``w``; the window slides by ``d_{i+m} - d_i``.

    ``xk[t]`` is the phase at ``i + k m``.  Returns ``(sum, w after the last slide)``.
    """
    s = 0.0
    for t in range(x0.size):
        s += w * w
        w += (x3[t] - 2.0 * x2[t] + x1[t]) - (x2[t] - 2.0 * x1[t] + x0[t])
    return s, w


@njit(cache=True, nogil=True)
def window_sums(x, base, ms, fams, los, his, strided, wsum, block, out_all, out_str):
    """Accumulate squared differences for starts ``los[j]..his[j]-1`` of every job ``j``.

    ``x[p - base]`` is the phase at position ``p``.  ``wsum[j]`` carries a modified job's running
    window sum from one call to the next (NaN before its first term).  Adds into ``out_all`` and,
    for ``strided`` jobs, the starts that are multiples of ``m`` into ``out_str``.
    """
    n_jobs = ms.size
    first = los.min()
    last = his.max()
    blk = first
    while blk < last:
        blk_end = blk + block
        for j in range(n_jobs):
            lo = max(los[j], blk)
            hi = min(his[j], blk_end)
            if hi <= lo:
                continue
            m = ms[j]
            fam = fams[j]
            p = lo - base
            q = hi - base
            if fam == D2:
                out_all[j] += _sum_d2(x[p:q], x[p + m : q + m], x[p + 2 * m : q + 2 * m])
            elif fam == D3:
                out_all[j] += _sum_d3(x[p:q], x[p + m : q + m], x[p + 2 * m : q + 2 * m], x[p + 3 * m : q + 3 * m])
            else:
                w = wsum[j]
                if np.isnan(w):
                    w = _sum_first_window(x, p, m)
                s, w = _sum_mod(x[p:q], x[p + m : q + m], x[p + 2 * m : q + 2 * m], x[p + 3 * m : q + 3 * m], w)
                out_all[j] += s
                wsum[j] = w
            if strided[j]:
                r = p + (-lo) % m
                if r < q:
                    if fam == D2:
                        out_str[j] += _sum_d2(x[r:q:m], x[r + m : q + m : m], x[r + 2 * m : q + 2 * m : m])
                    else:
                        out_str[j] += _sum_d3(
                            x[r:q:m], x[r + m : q + m : m], x[r + 2 * m : q + 2 * m : m], x[r + 3 * m : q + 3 * m : m]
                        )
        blk = blk_end


@njit(cache=True, nogil=True)
def _sum_first_window(x, p, m):
    """Sum of the ``m`` second differences starting at ``x[p]``."""
    w = 0.0
    for i in range(p, p + m):
        w += x[i + 2 * m] - 2.0 * x[i + m] + x[i]
    return w


@njit(cache=True, nogil=True)
def stream_sums(x0, x1, x2, x3, nt, fam, m, g, strided, wstate):
    """Squared differences of ``nt`` starts ``g..g+nt-1`` from aligned phase chunks.

    ``xk[t]`` is the phase at ``g + t + k m``.  Returns ``(sum, strided sum, new window sum)``.
    """
    s = 0.0
    ss = 0.0
    w = wstate
    if fam == D2:
        s = _sum_d2(x0[:nt], x1[:nt], x2[:nt])
    elif fam == D3:
        s = _sum_d3(x0[:nt], x1[:nt], x2[:nt], x3[:nt])
    else:
        s, w = _sum_mod(x0[:nt], x1[:nt], x2[:nt], x3[:nt], w)
    if strided and fam != MOD:
        r = (-g) % m
        if r < nt:
            if fam == D2:
                ss = _sum_d2(x0[r:nt:m], x1[r:nt:m], x2[r:nt:m])
            else:
                ss = _sum_d3(x0[r:nt:m], x1[r:nt:m], x2[r:nt:m], x3[r:nt:m])
    return s, ss, w


@njit(cache=True, nogil=True)
def _chain(fam, y0, a, b, c, lo, hi, d):
    """Terms ``lo .. hi-1`` of a chain from ``d``, the term at ``lo``: returns the term at ``hi``
    and the sum of the squares.  ``y0[t]``, ``a[t]``, ``b[t]``, ``c[t]`` are the rates at
    ``i, i+m, i+2m, i+3m`` for the start ``i`` of position ``t``."""
    s = 0.0
    if fam == D2:
        for t in range(lo, hi):
            s += d * d
            d += b[t] - 2.0 * a[t] + y0[t]
    else:
        for t in range(lo, hi):
            s += d * d
            d += (c[t] - y0[t]) - 3.0 * (b[t] - a[t])
    return d, s


@njit(cache=True, nogil=True)
def chain_sums(y0, ys, g, fams, ms, k1, k2, k3, counts, strided, d, next_s, out_all, out_str):
    """Advance every chain job over its starts ``g .. g+len(y0)-1``.

    A job's terms are ``d_i = x_{i+2m} - 2x_{i+m} + x_i`` (``fams[j] == D2``) or
    ``x_{i+3m} - 3x_{i+2m} + 3x_{i+m} - x_i`` (``D3``) for starts ``i = 0 .. counts[j]-1``; with
    ``x_{k+1} - x_k = y_k`` they obey ``d_{i+1} = d_i + y_{i+2m} - 2y_{i+m} + y_i`` (third
    difference: ``+ y_{i+3m} - 3y_{i+2m} + 3y_{i+m} - y_i``), so the rates at the job's lags and
    its current term ``d[j]`` are all a step needs.  ``y0`` holds the rates from ``g``, row ``k``
    of ``ys`` those from ``g`` plus the ``k``-th lag; ``k1[j]``, ``k2[j]``, ``k3[j]`` are the rows
    of ``m``, ``2m``, ``3m`` (the third unused by a second difference).  Adds each term's square into
    ``out_all[j]``, and for ``strided`` jobs the squares of the terms at ``next_s[j]``,
    ``next_s[j] + m``, ... into ``out_str[j]``.  Reads no rate past the record's last sample.
    """
    L = y0.size
    for j in range(ms.size):
        cnt = counts[j]
        hi = min(L, cnt - g)
        if hi <= 0:
            continue
        upd = min(hi, cnt - 1 - g)  # (the job's last term has no successor)
        fam = fams[j]
        a = ys[k1[j]]
        b = ys[k2[j]]
        c = ys[k3[j]]
        dj = d[j]
        t = 0
        total = 0.0
        if strided[j]:
            while next_s[j] - g < hi:
                r = next_s[j] - g
                dj, s = _chain(fam, y0, a, b, c, t, r, dj)
                total += s
                out_str[j] += dj * dj
                t = r
                next_s[j] += ms[j]
        dj, s = _chain(fam, y0, a, b, c, t, upd, dj)
        total += s
        if upd < hi:
            total += dj * dj
        out_all[j] += total
        d[j] = dj
