"""The compiled loops of :class:`~gyrocompass.core.estimation.gls.GLSEstimator` (numba), each over a
leading axis of runs (a live run is a batch of one, a campaign's batched engine passes thousands):
the recursive whitening of a dwell (:class:`~.whitening.DwellWhitening`), the fit from the Gram
matrices (:func:`~.gls_fit.fit_grams`) and the whitened residuals of the screening.  As small NumPy
calls these cost more in call overhead than in arithmetic; here each is one compiled loop
(``cache=True``: compiled once per machine, then loaded).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


#: Reassociation lets the compiler vectorise the dot products (the sums' order, not their terms,
#: changes: the figures move in the last bits only); no assumption about NaN or infinity.
_FAST = {"reassoc", "contract"}


@njit(cache=True, nogil=True)
def _sweep(G, j):  # pragma: no cover - compiled
    """Column ``j`` swept out of the small symmetric ``G`` in place (a Schur complement)."""
    m = G.shape[0]
    d = G[j, j]
    row = G[j].copy()
    for i in range(m):
        r = G[i, j]
        for k in range(m):
            G[i, k] = G[i, k] - r * row[k] / d


@njit(cache=True, nogil=True)
def fit_runs(G, n_dwells, a, grid, grid_cos, grid_sin, enough, nu0, delta_chi2, out, nu):  # pragma: no cover - compiled
    """The fit of every run from its Gram matrix (:func:`~.gls_fit.fit_grams`, whose notes say
    what each step is).  ``out`` (runs x 12) receives per run: valid, heading, variance with the
    temperature coefficient unknown and known, variance factor, dof, ambiguous, the rival
    minimum (nan without one), amplitude, its sd (nan without them), and two spare columns;
    ``nu`` (runs x m) the nuisance columns fitted."""
    runs, m = G.shape[0], G.shape[1]
    mu = m - 1
    ng = grid.size
    for r in range(runs):
        for c in range(12):
            out[r, c] = math.nan
        out[r, 0] = 0.0
        for c in range(m):
            nu[r, c] = False
        n = n_dwells[r]
        if n < 4 or not enough[r]:
            continue
        g = G[r]
        # the nuisances, swept out one at a time: the bias; the turn's own bias and each step
        # where its column differs from those before; the temperature coefficient likewise
        nu[r, 2] = True
        partial = g.copy()
        _sweep(partial, 2)
        for j in range(4, mu):
            if g[j, j] > 0.0 and partial[j, j] > 1e-9 * g[j, j]:
                nu[r, j] = True
                _sweep(partial, j)
        full = partial.copy()
        if partial[3, 3] > 1e-9 * max(g[3, 3], 1e-300):
            nu[r, 3] = True
            _sweep(full, 3)
        cc, cs, cm = full[0, 0], full[0, 1], full[0, mu]
        ss, sm, mm = full[1, 1], full[1, mu], full[mu, mu]
        # the cost on the grid, its minima, Newton steps from each
        costs = np.empty(ng)
        for k in range(ng):
            c, s = grid_cos[k], grid_sin[k]
            costs[k] = mm - 2 * a * (c * cm - s * sm) + a * a * (c * c * cc - 2 * c * s * cs + s * s * ss)
        found_cost = np.empty(ng)
        found_psi = np.empty(ng)
        nf = 0
        for k in range(ng):
            if costs[k] <= costs[(k - 1) % ng] and costs[k] <= costs[(k + 1) % ng]:
                psi = grid[k]
                for _ in range(40):
                    c, s = math.cos(psi), math.sin(psi)
                    d1 = 2 * a * (s * cm + c * sm) + a * a * (-2 * c * s * cc - 2 * (c * c - s * s) * cs + 2 * s * c * ss)
                    d2 = 2 * a * (c * cm - s * sm) + a * a * (-2 * (c * c - s * s) * cc + 8 * c * s * cs
                                                             + 2 * (c * c - s * s) * ss)
                    step = -d1 / d2 if d2 > 0 else -0.05 * (1.0 if d1 >= 0 else -1.0)
                    psi += max(-0.3, min(0.3, step))
                    if abs(step) < 1e-13:
                        break
                c, s = math.cos(psi), math.sin(psi)
                found_cost[nf] = mm - 2 * a * (c * cm - s * sm) + a * a * (c * c * cc - 2 * c * s * cs + s * s * ss)
                found_psi[nf] = (psi + math.pi) % (2.0 * math.pi) - math.pi
                nf += 1
        if nf == 0:
            continue
        # by cost, then angle; the minima are few (one to three), so a stable insertion sort (numba's
        # own argsort of kind mergesort, the same order, took 2.4 s to compile on a fresh cache)
        order = np.empty(nf, np.int64)
        for k in range(nf):
            j = k
            while j > 0 and found_cost[order[j - 1]] > found_cost[k]:
                order[j] = order[j - 1]
                j -= 1
            order[j] = k
        best = order[0]
        for k in range(1, nf):  # equal costs: the smaller angle first, as sorting the pairs would
            o = order[k]
            if found_cost[o] == found_cost[best] and found_psi[o] < found_psi[best]:
                best = o
        best_cost, psi = found_cost[best], found_psi[best]
        extra = -1  # the turn's own bias and the steps, where fitted
        for j in range(m):
            if nu[r, j] and j != 3:
                extra += 1
        dof_res = max(n - 3 - extra, 0)
        factor = (nu0 + best_cost) / (nu0 + dof_res)
        other = math.nan
        ambiguous = False
        for k in range(nf):
            o = order[k]
            if o == best:
                continue
            d = (found_psi[o] - psi + math.pi) % (2.0 * math.pi) - math.pi
            if abs(d) > 0.1:
                other = found_psi[o]
                ambiguous = (found_cost[o] - best_cost) / factor < delta_chi2
                break
        c, s = math.cos(psi), math.sin(psi)
        g0, g1 = -a * s, -a * c
        info_all = g0 * g0 * full[0, 0] + 2 * g0 * g1 * full[0, 1] + g1 * g1 * full[1, 1]
        info_known = g0 * g0 * partial[0, 0] + 2 * g0 * g1 * partial[0, 1] + g1 * g1 * partial[1, 1]
        if not (info_all > 0 and info_known > 0 and math.isfinite(info_all) and math.isfinite(info_known)):
            continue
        var_all, var_known = 1.0 / info_all, 1.0 / info_known
        out[r, 0] = 1.0
        out[r, 1] = psi
        out[r, 2] = var_all
        out[r, 3] = var_known
        out[r, 4] = factor
        out[r, 5] = nu0 + dof_res
        out[r, 6] = 1.0 if ambiguous else 0.0
        out[r, 7] = other
        det_a = cc * ss - cs * cs
        if det_a > 0 and math.isfinite(det_a):
            coef0, coef1 = (ss * cm - cs * sm) / det_a, (cc * sm - cs * cm) / det_a
            amp = math.hypot(coef0, coef1)
            free = (nu0 + max(mm - (cm * coef0 + sm * coef1), 0.0)) / (nu0 + max(n - 4 - extra, 0))
            u0, u1 = (coef0 / amp, coef1 / amp) if amp > 0 else (0.0, 0.0)
            out[r, 8] = amp
            out[r, 9] = math.sqrt(max(free * (u0 * u0 * ss - 2 * u0 * u1 * cs + u1 * u1 * cc) / det_a, 0.0))


@njit(cache=True, nogil=True, fastmath=_FAST)
def whiten_dwells(M, Z, G, start, T, t_ref, s0, n, tau, k2, which, p_tab, e_tab, q_tab, own_tab, v, W,
                  h_gap, h_e, h_p, h_H, h_d):  # pragma: no cover - compiled
    """Dwell ``n`` of every run through the recursive whitening of
    :class:`~.whitening.DwellWhitening` (whose notes give the recursion), in place.

    Per run ``r``: ``M[r]`` (P x P) and ``Z[r]`` (P x m) are the sums ``sum H_i H_i'`` and
    ``sum H_i w_i'`` over the earlier dwells, at the end of the last one (``t_ref[r]``);
    ``start[r]`` and ``T[r]`` the dwell's start and length, ``s0[r]`` the run's first start;
    ``tau`` the K Gauss-Markov time constants, ``k2`` the random walk's intensity; row
    ``which[r]`` of the tables holds what depends on the dwell's length (its shapes and ``k2``,
    its decays and 1, its own numbers, its variance without the walk); ``v[r]`` (m) its columns.
    Writes the whitened row ``W[r]``, adds ``w w'`` to ``G[r]``, and keeps the dwell's decays,
    generators and diagonal at index ``n`` of the ``h_*`` arrays (dwell first, then run).
    """
    P = M.shape[1]
    K = P - 1
    m = Z.shape[2]
    Mp = np.empty(P)
    g = np.empty(P)
    q = np.empty(P)
    for r in range(M.shape[0]):
        u = which[r]
        p = p_tab[u]
        e = e_tab[u]
        for a in range(K):
            g[a] = math.exp(-(start[r] - t_ref[r]) / tau[a]) if n > 0 else 1.0
            q[a] = q_tab[u, a]
        g[K] = 1.0
        q[K] = start[r] - s0[r] + T[r] / 2.0
        var = own_tab[u] + k2 * (start[r] - s0[r] + T[r] / 3.0)
        for a in range(P):
            for b in range(P):
                M[r, a, b] *= g[a] * g[b]
            for c in range(m):
                Z[r, a, c] *= g[a]
        ss = 0.0
        for a in range(P):
            acc = 0.0
            for b in range(P):
                acc += M[r, a, b] * p[b]
            Mp[a] = acc
            ss += p[a] * acc
        rest = var - ss
        floor = var * 1e-12
        dd = math.sqrt(rest if rest > floor else floor)
        for c in range(m):
            acc = 0.0
            for a in range(P):
                acc += p[a] * Z[r, a, c]
            W[r, c] = (v[r, c] - acc) / dd
        for a in range(P):
            h = (q[a] - e[a] * Mp[a]) / dd
            h_H[n, r, a] = h
            h_gap[n, r, a] = g[a]
            h_e[n, r, a] = e[a]
            h_p[n, r, a] = p[a]
        h_d[n, r] = dd
        for a in range(P):
            for b in range(P):
                M[r, a, b] = e[a] * M[r, a, b] * e[b] + h_H[n, r, a] * h_H[n, r, b]
            for c in range(m):
                Z[r, a, c] = e[a] * Z[r, a, c] + h_H[n, r, a] * W[r, c]
        for a in range(m):
            for b in range(m):
                G[r, a, b] += W[r, a] * W[r, b]


@njit(cache=True, nogil=True)
def residual_runs(W, G, nu, heading, a, n, E):  # pragma: no cover - compiled
    """Each dwell's whitened residual against its run's fit (:func:`~.gls_fit.residuals`):
    ``E[r, i]`` for the first ``n`` rows of ``W[r]`` (runs x N x m), with the nuisance columns
    ``nu[r]`` fitted at the heading ``heading[r]`` by their normal equations from ``G[r]``."""
    m = G.shape[1]
    mu = m - 1
    for r in range(G.shape[0]):
        b0, b1 = a * math.cos(heading[r]), -a * math.sin(heading[r])
        cols = np.empty(m, dtype=np.int64)
        k = 0
        for j in range(m):
            if nu[r, j]:
                cols[k] = j
                k += 1
        A = np.empty((k, k + 1))
        for x in range(k):
            i = cols[x]
            for y in range(k):
                A[x, y] = G[r, i, cols[y]]
            A[x, k] = G[r, i, mu] - G[r, i, 0] * b0 - G[r, i, 1] * b1
        for p in range(k):  # elimination (symmetric positive definite: no pivoting)
            for x in range(p + 1, k):
                f = A[x, p] / A[p, p]
                for y in range(p, k + 1):
                    A[x, y] -= f * A[p, y]
        coef = np.zeros(k)
        for x in range(k - 1, -1, -1):
            acc = A[x, k]
            for y in range(x + 1, k):
                acc -= A[x, y] * coef[y]
            coef[x] = acc / A[x, x]
        for i in range(n):
            e = W[r, i, mu] - W[r, i, 0] * b0 - W[r, i, 1] * b1
            for x in range(k):
                e -= W[r, i, cols[x]] * coef[x]
            E[r, i] = e


@njit(cache=True, nogil=True)
def whiten_columns(gap, dwell, p, H, d, run, lo, n, U, out):  # pragma: no cover - compiled
    """Rows ``lo .. n-1`` of ``L^-1 U`` for run ``run``, columns ``U`` zero above row ``lo``, into
    ``out`` (:meth:`~.whitening.DwellWhitening.whiten_from`): the recursion of
    :func:`whiten_dwells` rerun from the generators kept per dwell, each column on its own."""
    P = gap.shape[2]
    for j in range(U.shape[1]):
        z = np.zeros(P)
        for i in range(lo, n):
            s = 0.0
            for a in range(P):
                z[a] *= gap[i, run, a]
                s += p[i, run, a] * z[a]
            w = (U[i - lo, j] - s) / d[i, run]
            out[i - lo, j] = w
            for a in range(P):
                z[a] = dwell[i, run, a] * z[a] + H[i, run, a] * w

