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
    """The pass' sums of a chunk of ``L`` samples: ``sum_t z_t`` and ``sum_t (L-1-t) z_t``,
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
def _chain(fam, r0, r1, r2, r3, lo, hi, d, u):
    """Starts of positions ``lo .. hi-1`` of a chain from ``d`` (and ``u``), the state at ``lo``,
    each followed by its update: returns the state at ``hi`` and the sum of the terms' squares.
    ``r0[t]``, ``r1[t]``, ``r2[t]``, ``r3[t]`` are the rates at ``i, i+m, i+2m, i+3m`` for the
    start ``i`` of position ``t``; each increment is written as differences of rates, so that its
    rounding is that of the rates' spread, not of their level."""
    s = 0.0
    if fam == D2:
        for t in range(lo, hi):
            s += d * d
            d += (r2[t] - r1[t]) - (r1[t] - r0[t])
    elif fam == D3:
        for t in range(lo, hi):
            s += d * d
            d += (r3[t] - r0[t]) - 3.0 * (r2[t] - r1[t])
    else:
        for t in range(lo, hi):
            s += d * d
            d += u
            u += (r3[t] - r0[t]) - 3.0 * (r2[t] - r1[t])
    return d, u, s


@njit(cache=True, nogil=True)
def chain_sums(y, ys, g, fams, ms, spans, rows, counts, strided, d, u, next_i, next_s, out_all, out_str, last):
    """Advance every chain job over the starts whose last rate is in ``y``, the rates from ``g``
    (with ``last``, ``y`` ends the record: over all the remaining starts).

    A job's terms, for starts ``i = 0 .. counts[j]-1``, are ``d_i = x_{i+2m} - 2x_{i+m} + x_i``
    (``D2``), ``x_{i+3m} - 3x_{i+2m} + 3x_{i+m} - x_i`` (``D3``), or the sum of ``m`` second
    differences from ``i`` (``MOD``).  With ``x_{k+1} - x_k = y_k`` they obey
    ``d_{i+1} = d_i + y_{i+2m} - 2y_{i+m} + y_i`` (``D2``) and
    ``d_{i+1} = d_i + y_{i+3m} - 3y_{i+2m} + 3y_{i+m} - y_i`` (``D3``); a modified job's sum
    slides by ``u_i = d_{i+m} - d_i``, which itself moves by the ``D3`` increment.  So a step
    needs only the rates at the job's lags and its state ``d[j]`` (``u[j]``).

    A start ``i`` is served at the step whose chunk holds the rate at ``i + spans[j]``; position
    ``t`` of ``y`` and of every row of ``ys`` belongs to the start ``g - spans[j] + t``, and
    ``rows[j, k]`` is the row of ``ys`` with the rates at ``i + k m`` for ``k < spans[j] / m``
    (the rate at ``i + spans[j]`` is ``y``'s).  Adds each term's square into ``out_all[j]``, and
    for ``strided`` jobs the squares of the terms at ``next_s[j]``, ``next_s[j] + m``, ... into
    ``out_str[j]``.  Reads no rate past the record's last sample.
    """
    L = y.size
    for j in range(ms.size):
        cnt = counts[j]
        base = g - spans[j]
        hi = cnt if last else min(cnt, g + L - spans[j])
        if hi <= next_i[j]:
            continue
        fam = fams[j]
        r0 = ys[rows[j, 0]]
        r1 = ys[rows[j, 1]]
        r2 = y if fam == D2 else ys[rows[j, 2]]
        r3 = y
        # starts below `full` read rates for their update; a modified job's last two and the
        # others' last one read none
        full = min(hi, cnt - 2 if fam == MOD else cnt - 1)
        t = next_i[j] - base
        t_full = max(t, full - base)
        dj = d[j]
        uj = u[j]
        total = 0.0
        if strided[j]:
            while next_s[j] - base < t_full:
                r = next_s[j] - base
                dj, uj, s = _chain(fam, r0, r1, r2, r3, t, r, dj, uj)
                total += s
                out_str[j] += dj * dj
                t = r
                next_s[j] += ms[j]
        dj, uj, s = _chain(fam, r0, r1, r2, r3, t, t_full, dj, uj)
        total += s
        for t in range(t_full, hi - base):  # the job's last starts: no rate to read
            total += dj * dj
            if strided[j] and base + t == next_s[j]:
                out_str[j] += dj * dj
                next_s[j] += ms[j]
            dj += uj  # (only a modified job's next-to-last start has a successor here; u is 0 for the others)
        out_all[j] += total
        d[j] = dj
        u[j] = uj
        next_i[j] = hi
