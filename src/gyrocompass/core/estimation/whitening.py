"""The dwell means whitened one at a time in ``O(K^2)`` numbers each: the factor of the GLS.

The generalised least squares of :mod:`.gls` needs, for each new dwell mean, its row of the
inverse Cholesky factor of the dwells' noise covariance applied to its regressors (the whitened
row).  Under the gyro model every correlated part of that covariance is Markov
(:mod:`gyrocompass.core.physics.dwell_noise`): each Gauss-Markov term (the flicker's components,
the bias wander) between an earlier dwell ``a`` and a later ``b`` is ``f_a(t) . s_b`` with
``f_a`` the earlier dwell's own number decayed to the later's start and ``s_b`` the later's
averaging shape, and the rate random walk's is ``K^2 (s_a - s_0 + T_a / 2)``.  The covariance is
the diagonal plus a semiseparable part of rank ``P = K + 1``, and its Cholesky factor is too:
row ``n`` of the factor is ``L[n, i] = p_n . H_i`` for generators ``H_i`` of ``P`` numbers each.
With ``M = sum_i H_i H_i'`` and ``Z = sum_i H_i w_i'`` over the earlier dwells (decayed to the
new dwell's start by the diagonal ``D``), dwell ``n`` with generators ``p_n`` (its shapes and
``K^2``), ``q_n`` (its own numbers and ``s_n - s_0 + T_n / 2``), variance ``sigma_n^2`` and
columns ``v_n`` gives

- the factor's diagonal ``d_n = sqrt(sigma_n^2 - p_n' M p_n)``,
- the whitened row ``w_n = (v_n - Z' p_n) / d_n``,
- its generator ``H_n = (q_n - D_n M p_n) / d_n`` (``D_n`` the decay over the dwell),

after which ``M <- D_n M D_n + H_n H_n'`` and ``Z <- D_n Z + H_n w_n'``.  This is the forward
substitution of the dense factor, term for term, at a cost that does not grow with the run
(tested against the dense Cholesky of
:meth:`~.noise_model.NoiseModel.dwell_mean_covariance_rad2_s2`).  It holds a batch of runs
(a campaign's, :mod:`gyrocompass.campaigns.batched`); one live run is a batch of one.
"""

from __future__ import annotations

import numpy as np

from gyrocompass.core.conventions import RAD_PER_DEG
from gyrocompass.core.estimation._gls_kernel import whiten_columns, whiten_dwells
from gyrocompass.core.estimation.noise_model import NoiseModel
from gyrocompass.core.physics.gyro_model import markov_terms


class DwellWhitening:
    """The recursive whitening of each run's dwell means (see the module notes).

    :meth:`add` takes every run's next dwell (its start, length and ``m`` columns) and returns
    their whitened rows, adding them to the Gram matrices :attr:`G`; :meth:`whiten_from` whitens
    further columns that are zero before a given dwell (the bias-step search's), from the
    generators kept per dwell.
    """

    def __init__(self, model: NoiseModel, columns: int, runs: int = 1, capacity: int = 16) -> None:
        spec = model.spec
        taus, sds = markov_terms(spec)
        self.model = model
        self.tau = np.asarray(taus, dtype=float)
        self.var = np.asarray(sds, dtype=float) ** 2
        self.k2 = spec.rrw_deg_s_rts**2 * RAD_PER_DEG**2
        self.runs, self.columns = runs, columns
        P = self.tau.size + 1
        self.M = np.zeros((runs, P, P))
        self.Z = np.zeros((runs, P, columns))
        self.G = np.zeros((runs, columns, columns))
        self.n = 0
        self._t_ref = np.zeros(runs)
        self._s0 = np.zeros(runs)
        self._rows: dict[float, int] = {}  # a dwell length's row of the tables below
        self._p_tab = np.zeros((64, P))
        self._e_tab = np.zeros((64, P))
        self._q_tab = np.zeros((64, P - 1))
        self._own_tab = np.zeros(64)
        cap = max(int(capacity), 1)
        # what the bias-step search needs of each dwell: its decays, generators and diagonal
        self._gap = np.zeros((cap, runs, P))  # dwell first: a dwell's numbers of every run lie together
        self._dwell = np.zeros((cap, runs, P))
        self._p = np.zeros((cap, runs, P))
        self._H = np.zeros((cap, runs, P))
        self._d = np.zeros((cap, runs))

    def _table(self, T: float) -> int:
        """The row of the per-length tables for a dwell of ``T`` s (a run's dwells mostly share
        one length): the terms' averaging shapes and ``K^2``, their decays over the dwell and 1,
        the dwell's own numbers, the variance of one mean without the walk; (rad/s)^2 units."""
        row = self._rows.get(T)
        if row is None:
            if len(self._rows) == self._p_tab.shape[0]:
                for name in ("_p_tab", "_e_tab", "_q_tab", "_own_tab"):
                    a = getattr(self, name)
                    setattr(self, name, np.concatenate([a, np.zeros_like(a)]))
            row = self._rows[T] = len(self._rows)
            K = self.tau.size
            r = self.tau / T
            decay = np.exp(-T / self.tau)
            shape = (1.0 - decay) / T
            gm = float(np.sum(self.var * 2.0 * r * (1.0 - r * (1.0 - decay))))
            self._p_tab[row, :K], self._p_tab[row, K] = shape, self.k2
            self._e_tab[row, :K], self._e_tab[row, K] = decay, 1.0
            self._q_tab[row] = self.var * self.tau * self.tau * shape * RAD_PER_DEG**2
            self._own_tab[row] = (float(self.model.white_mean_var_deg2_s2(T)) + gm) * RAD_PER_DEG**2
        return row

    def add(self, start_s: np.ndarray, duration_s: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Every run's next dwell: start and length (s, arrays over the runs) and its columns
        (runs x m); returns the whitened rows (runs x m)."""
        start = np.asarray(start_s, dtype=float)
        T = np.asarray(duration_s, dtype=float)
        if T.size == 1 or np.all(T == T[0]):
            which = np.full(T.size, self._table(float(T[0])), dtype=np.int64)
        else:  # dwells of different lengths in one batch (by a sample): each length's row
            lengths, inverse = np.unique(T, return_inverse=True)
            which = np.array([self._table(float(t)) for t in lengths], dtype=np.int64)[inverse]
        W = np.empty((self.runs, self.columns))
        self._whiten(start, T, which, np.ascontiguousarray(v, dtype=float), W)
        return W

    def add_one(self, start_s: float, duration_s: float, v: np.ndarray, out: np.ndarray) -> None:
        """:meth:`add` for a batch of one (a live run's next dwell), its whitened row written
        into ``out`` (1 x m, contiguous); ``v`` its columns (1 x m)."""
        self._whiten(np.array([start_s]), np.array([duration_s]), np.array([self._table(float(duration_s))]),
                     v, out)

    def _whiten(self, start: np.ndarray, T: np.ndarray, which: np.ndarray, v: np.ndarray, W: np.ndarray) -> None:
        n = self.n
        if n == 0:
            self._s0 = start.copy()
        if n == self._d.shape[0]:
            for name in ("_gap", "_dwell", "_p", "_H", "_d"):
                a = getattr(self, name)
                setattr(self, name, np.concatenate([a, np.zeros_like(a)], axis=0))
        whiten_dwells(self.M, self.Z, self.G, start, T, self._t_ref, self._s0, n, self.tau, self.k2, which,
                      self._p_tab, self._e_tab, self._q_tab, self._own_tab, v, W,
                      self._gap, self._dwell, self._p, self._H, self._d)
        self._t_ref = start + T
        self.n = n + 1

    def take(self, run: int) -> DwellWhitening:
        """Run ``run``'s whitening on its own (a batch of one, its state copied)."""
        one = DwellWhitening.__new__(DwellWhitening)
        one.__dict__.update(self.__dict__)
        one.runs = 1
        one._rows = dict(self._rows)
        for name in ("_p_tab", "_e_tab", "_q_tab", "_own_tab"):
            setattr(one, name, getattr(self, name).copy())
        for name in ("M", "Z", "G", "_t_ref", "_s0"):
            setattr(one, name, getattr(self, name)[run : run + 1].copy())
        for name in ("_gap", "_dwell", "_p", "_H", "_d"):
            setattr(one, name, np.ascontiguousarray(getattr(self, name)[:, run : run + 1]))
        return one

    def whiten_from(self, run: int, lo: int, U: np.ndarray) -> np.ndarray:
        """Columns ``U`` (rows ``lo .. n-1`` of them; zero before ``lo``) of run ``run``
        whitened: rows ``lo .. n-1`` of ``L^-1 U``."""
        U = np.ascontiguousarray(U, dtype=float)
        out = np.empty_like(U)
        whiten_columns(self._gap, self._dwell, self._p, self._H, self._d, int(run), int(lo), int(self.n), U, out)
        return out
