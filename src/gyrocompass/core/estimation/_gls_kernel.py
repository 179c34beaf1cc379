"""The compiled inner step of :class:`~gyrocompass.core.estimation.gls.GLSEstimator` (numba).

Growing the Cholesky factor by one dwell is a forward substitution over every earlier dwell and
the whitening of the new dwell's regressors against all earlier whitened rows: a few thousand
operations for a run's ninety dwells, which as small NumPy and SciPy calls cost more in call
overhead than in arithmetic.  Here it
is one compiled loop (``cache=True``: compiled once per machine, then loaded).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True)
def append_dwell(L, W, G, n, cross, var, v):  # pragma: no cover - compiled
    """Add dwell ``n`` to the factor ``L`` (lower triangular), the whitened rows ``W`` and their
    Gram matrix ``G`` (5 x 5), in place.

    ``cross`` holds the new dwell's covariances with dwells ``0 .. n-1``, ``var`` its variance and
    ``v`` its five columns (cos, sin, 1, T - T_ref, mean).  Row ``n`` of ``L`` solves
    ``L[:n, :n] row = cross``; its diagonal is ``sqrt(var - row . row)`` (kept positive); the
    whitened row is ``(v - row W[:n]) / diag``.  Returns the diagonal.
    """
    ss = 0.0
    for i in range(n):
        acc = cross[i]
        for j in range(i):
            acc -= L[i, j] * L[n, j]
        r = acc / L[i, i]
        L[n, i] = r
        ss += r * r
    rest = var - ss
    floor = var * 1e-12
    diag = math.sqrt(rest if rest > floor else floor)
    L[n, n] = diag
    m = W.shape[1]
    for c in range(m):
        acc = v[c]
        for i in range(n):
            acc -= L[n, i] * W[i, c]
        W[n, c] = acc / diag
    for a in range(m):
        for b in range(m):
            G[a, b] += W[n, a] * W[n, b]
    return diag
