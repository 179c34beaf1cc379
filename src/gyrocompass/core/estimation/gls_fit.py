"""The heading from the whitened Gram matrices of many runs at once: the fit of :mod:`.gls`.

:class:`~.gls.GLSEstimator` keeps, per run, the Gram matrix ``G`` of its whitened columns
(``g cos theta``, ``g sin theta``, the bias, the temperature, the turn's direction, a column per
bias step found, the mean last).  Everything the fit reports follows from ``G`` alone, and this
module computes it for a leading axis of runs: a live experiment is a batch of one
(:meth:`~.gls.GLSEstimator.fit`), a campaign's batched engine
(:mod:`gyrocompass.campaigns.batched`) passes every run of a chunk at once.  There is no other
copy of these steps.

The steps (see :mod:`.gls` for the model): the nuisances are swept out of ``G`` one at a time,
each a Schur complement (the bias always; the turn's own bias and each step where its column
differs from those before it; the temperature coefficient where it differs from them), which
leaves the cost as a trigonometric polynomial of degree 2 in ``psi``; its minima are found on a
72-point grid and polished by Newton steps; the best is the heading, the next one at least 0.1 rad
away the rival quadrant, ambiguous while it lies less than
:data:`~.gls.QUADRANT_DELTA_CHI2` worse (scaled by the variance factor); the heading's variance is
the inverse of its information with the nuisances profiled out, without and with the temperature
coefficient known; the amplitude fitted freely gives the latitude.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import special

from gyrocompass.core.estimation._gls_kernel import fit_runs, residual_runs

#: Pseudo-degrees of freedom of the sensor file's noise level in the variance factor (see
#: :mod:`.gls`).  Campaigns with files 30 % off both ways (docs/north-finding.md) kept the coverage
#: of the 2-sigma within 93-97 % at every hour only with the file worth about one dwell: the
#: residuals decide, and the Student quantile pays for their few degrees of freedom early on.
NU0 = 1.0
#: A second minimum this much worse (in chi-square units) no longer makes the quadrant ambiguous.
QUADRANT_DELTA_CHI2 = 16.0
#: The whitened columns' places: g cos theta, g sin theta, the bias, the temperature, the turn's
#: direction, the bias steps from here, the mean last.
BIAS, TEMP, DIR, STEPS = 2, 3, 4, 5
_GRID = np.linspace(-math.pi, math.pi, 72, endpoint=False)
_GRID_COS, _GRID_SIN = np.cos(_GRID), np.sin(_GRID)


@dataclass(frozen=True)
class GramFits:
    """The fits of a batch of runs (radians, rad/s), one element per run; see
    :class:`~.gls.GLSFit` for the meaning of each.  ``valid`` is False where a run has no fit
    (its other fields are then meaningless), ``nuisances`` marks the columns fitted as
    nuisances (for the residuals of the screening), ``other_heading_rad`` is nan without a rival
    minimum."""

    valid: np.ndarray
    heading_rad: np.ndarray
    heading_var_rad2: np.ndarray
    noise_var_rad2: np.ndarray
    temperature_var_rad2: np.ndarray
    stage_var_rad2: np.ndarray
    variance_factor: np.ndarray
    dof: np.ndarray
    ambiguous: np.ndarray
    other_heading_rad: np.ndarray
    amplitude_rad_s: np.ndarray
    amplitude_sd_rad_s: np.ndarray
    nuisances: np.ndarray


def fit_grams(G: np.ndarray, n_dwells: np.ndarray, amplitude_rad_s: float, stage_var_rad2: np.ndarray,
              enough: np.ndarray) -> GramFits:
    """The fit of every run from its Gram matrix (see the module notes), in one compiled loop
    over the runs (:func:`~._gls_kernel.fit_runs`).

    Parameters
    ----------
    G : ndarray, runs x m x m
        The Gram matrices of the whitened columns (the mean last).
    n_dwells : ndarray of int
        Each run's dwells in ``G``.
    amplitude_rad_s : float
        The observable Earth rate the heading is fitted with, ``Omega_e cos(lat)``.
    stage_var_rad2 : ndarray
        The stage's share of each run's heading variance.
    enough : ndarray of bool
        Whether a run's dwells stand at three distinct angles at least (without, no fit).
    """
    G = np.ascontiguousarray(G, dtype=float)
    runs, m = G.shape[0], G.shape[1]
    out = np.empty((runs, 12))
    nu = np.empty((runs, m), dtype=np.bool_)
    fit_runs(G, np.ascontiguousarray(n_dwells, dtype=np.int64), float(amplitude_rad_s), _GRID, _GRID_COS, _GRID_SIN,
             np.ascontiguousarray(enough, dtype=np.bool_), NU0, QUADRANT_DELTA_CHI2, out, nu)
    valid = out[:, 0] == 1.0
    var_stage = np.asarray(stage_var_rad2, dtype=float) * np.ones(runs)
    var_heading, var_noise, var_temp = _budget(out[:, 2], out[:, 3], out[:, 4], var_stage)
    return GramFits(valid, out[:, 1], var_heading, var_noise, var_temp, var_stage, out[:, 4], out[:, 5], out[:, 6] == 1.0,
                    out[:, 7], out[:, 8], out[:, 9], nu)


#: One run's fit from :func:`fit_gram`: heading, its variance, the noise, temperature and stage
#: shares, variance factor, dof, ambiguous, rival minimum, amplitude and its sd.
OneFit = tuple[float, float, float, float, float, float, float, bool, float, float, float]


def fit_gram(G: np.ndarray, n_dwells: int, amplitude_rad_s: float, stage_var_rad2: float,
             enough: bool) -> tuple[OneFit, list[bool]] | None:
    """One run's fit from its Gram matrix ``G`` (m x m): :func:`fit_grams` for a batch of one,
    in Python floats (a live run refits at every pair, and a batch's arrays cost more than its
    arithmetic there); the same compiled loop and :func:`_budget`.  None where the run has no
    fit; else the fields of :class:`GramFits` but ``valid`` and ``nuisances``, in their order, as
    floats (``ambiguous`` a bool), and the nuisance flags as a list."""
    m = G.shape[0]
    out = np.empty((1, 12))
    nu = np.empty((1, m), dtype=np.bool_)
    fit_runs(G.reshape(1, m, m), np.array([n_dwells], dtype=np.int64), float(amplitude_rad_s), _GRID, _GRID_COS, _GRID_SIN,
             np.array([enough], dtype=np.bool_), NU0, QUADRANT_DELTA_CHI2, out, nu)
    row = out[0].tolist()
    if row[0] != 1.0:
        return None
    var_stage = float(stage_var_rad2)
    var_heading, var_noise, var_temp = (float(v) for v in _budget(row[2], row[3], row[4], var_stage))
    return ((row[1], var_heading, var_noise, var_temp, var_stage, row[4], row[5], row[6] == 1.0, row[7], row[8], row[9]),
            nu[0].tolist())


def _budget(var_all, var_known, factor, var_stage):
    """The heading's variance and its noise and temperature shares from the fit's variances with
    the temperature coefficient unknown and known, scaled by the variance factor, with the
    stage's share added; floats or arrays."""
    var_noise = np.minimum(var_known, var_all)
    var_temp = np.maximum(var_all - var_noise, 0.0)
    return factor * (var_noise + var_temp) + var_stage, factor * var_noise, factor * var_temp


def residuals(W: np.ndarray, G: np.ndarray, fits: GramFits, amplitude_rad_s: float, n: int | None = None) -> np.ndarray:
    """Each dwell's whitened residual (runs x n) against its run's fit: the whitened mean less the
    Earth rate at the fitted heading and the nuisances fitted at that heading (``W`` runs x N x m,
    of which the first ``n`` rows, all without it; ``G`` its Gram matrices), in one compiled loop
    (:func:`~._gls_kernel.residual_runs`)."""
    n = W.shape[1] if n is None else int(n)
    E = np.empty((W.shape[0], n))
    residual_runs(W, np.ascontiguousarray(G, dtype=float), np.ascontiguousarray(fits.nuisances),
                  np.ascontiguousarray(fits.heading_rad, dtype=float), float(amplitude_rad_s), n, E)
    return E


def student_variance_scale(dof):
    """``(t / 2)^2``, ``t`` Student's quantile of the 95.45 % interval at ``dof`` degrees of
    freedom: the factor that makes twice the root of a variance whose noise level was estimated
    from ``dof`` residuals that interval's half-width.  Float or array."""
    if isinstance(dof, float):
        return _student_variance_scale_of(dof)
    return (special.stdtrit(dof, 0.5 + 0.9545 / 2.0) / 2.0) ** 2


@functools.lru_cache(maxsize=4096)
def _student_variance_scale_of(dof: float) -> float:
    """:func:`student_variance_scale` of one float (a run's few distinct ``dof`` recur at every
    refit and in every run of a campaign)."""
    return float((special.stdtrit(dof, 0.5 + 0.9545 / 2.0) / 2.0) ** 2)


def reported_var_rad2(heading_var_rad2, dof, ambiguous, other_heading_rad, heading_rad):
    """The variance a fit reports: its own scaled so that twice its square root is the Student
    95.45 % half-width for its degrees of freedom; while the quadrant is ambiguous, wide enough
    to span the rival minimum too (``other_heading_rad`` nan without one).  Floats or arrays."""
    var = heading_var_rad2 * student_variance_scale(dof)
    if (isinstance(var, float) and isinstance(other_heading_rad, float) and isinstance(heading_rad, float)
            and var >= 0.0):
        # one fit (a live run's, at every pair): the same steps in floats
        if not (ambiguous and math.isfinite(other_heading_rad)):
            return var
        half = abs((other_heading_rad - heading_rad + math.pi) % (2.0 * math.pi) - math.pi) + 2.0 * math.sqrt(var)
        return max(var, (half / 2.0) ** 2)
    with np.errstate(invalid="ignore"):
        half = np.abs((other_heading_rad - heading_rad + math.pi) % (2.0 * math.pi) - math.pi) + 2.0 * np.sqrt(var)
        return np.where(ambiguous & np.isfinite(other_heading_rad), np.maximum(var, (half / 2.0) ** 2), var)
