"""Attainable accuracy (section 2.4 of Iozan et al. 2012) and the Cramer-Rao bound.

- :func:`riccati_steady_state`: eqs. (9)-(10), the steady covariance of the EKF at a fixed
  Jacobian (the optimum is ``psi = 90 deg``);
- :func:`ekf_covariance_sequence`: the n-step covariance with the EKF equations;
- :func:`white_noise_crb_rad2`: the Cramer-Rao bound under white noise, in closed form;
- :func:`allan_two_position_sigma_rad`: ``sigma_A(T) / (A sqrt(2K))``;
- :func:`optimal_dwell_s`: the dwell that minimises that sigma for a fixed time budget and dead
  time (white plus flicker: ``T* = (N / F) sqrt(d)`` in closed form);
- :func:`cramer_rao_sequence`: the bound on any unbiased heading estimator for a schedule of
  dwells under the full noise model (white, flicker, Gauss-Markov, random walk), through the
  covariance of the dwell means, with the constant bias as a nuisance parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from gyrocompass.core.estimation.kalman import kalman_update
from gyrocompass.core.estimation.noise_model import NoiseModel


def riccati_steady_state(H: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steady prior and posterior covariance of a random-walk state under fixed ``H`` (eq. 10).

    Solves ``Q - (P+Q) H^T (H (P+Q) H^T + R)^{-1} H (P+Q) = 0`` through the discrete algebraic
    Riccati equation of the prior ``M = P + Q``.

    Raises
    ------
    ValueError
        When no steady state exists, e.g. at ``psi = 0`` where eq. (6) is singular.
    """
    H = np.atleast_2d(np.asarray(H, dtype=float))
    n = H.shape[1]
    if np.linalg.matrix_rank(H) < n:
        raise ValueError(
            f"the Jacobian has rank {np.linalg.matrix_rank(H)} < {n}: the state is not observable "
            "(at psi = 0 deg eq. (6) is singular) and the Riccati equation (10) has no solution"
        )
    try:
        M = linalg.solve_discrete_are(np.eye(n), H.T, np.asarray(Q, float), np.asarray(R, float))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"the Riccati equation (10) has no solution: {exc}") from None
    S = H @ M @ H.T + R
    P = M - M @ H.T @ np.linalg.solve(S, H @ M)
    return M, P


def ekf_covariance_sequence(P0: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray, n: int) -> np.ndarray:
    """Posterior covariances after 1..n steps of predict (``+Q``) and update at fixed ``H``.

    The first step updates ``P0`` directly (no prediction before the first measurement).
    """
    P = np.asarray(P0, dtype=float).copy()
    x = np.zeros(P.shape[0])
    zero = np.zeros(np.atleast_2d(H).shape[0])
    out = np.empty((n,) + P.shape)
    for k in range(n):
        if k:
            P = P + Q
        P = kalman_update(x, P, zero, zero, H, R).P  # the covariance does not depend on the data
        out[k] = P
    return out


def white_noise_crb_rad2(arw_rad_rts: float, amplitude_rad_s: float, sin2_dwell_s) -> float:
    """Cramer-Rao bound under white rate noise alone (rad^2).

    Dwell means of length ``T_i`` at headings ``psi_i`` have variances ``N^2 / T_i``, so the
    Fisher information on the heading is ``A^2 sum_i T_i sin^2(psi_i) / N^2`` (eq. (12) with
    ``sigma^2 = N^2 / T``); ``sin2_dwell_s`` is ``sum_i T_i sin^2(psi_i)``, s.  At east-west
    this is ``N^2 / (A^2 T_total)``.
    """
    if sin2_dwell_s <= 0:
        raise ValueError("no heading information: every dwell is north-south or of zero length")
    return arw_rad_rts**2 / (amplitude_rad_s**2 * sin2_dwell_s)


def allan_two_position_sigma_rad(avar_rad2_s2: float, amplitude_rad_s: float, pairs) -> np.ndarray:
    """``sigma_A(T) / (A sqrt(2 K))`` for ``K`` reversal pairs of dwell ``T`` (rad)."""
    k = np.asarray(pairs, dtype=float)
    return math.sqrt(avar_rad2_s2) / (amplitude_rad_s * np.sqrt(2.0 * k))


def optimal_dwell_s(model: NoiseModel, *, dead_time_s: float, duration_s: float) -> float:
    """Dwell minimising ``AVAR(T) (T + d)``, i.e. the heading variance for a fixed time budget.

    Searched on a fine log grid from 1 s to a quarter of the budget, under the full model.
    """
    if duration_s <= 4.0:
        raise ValueError(f"duration_s={duration_s} leaves no room for a dwell")
    grid = np.logspace(0.0, math.log10(duration_s / 4.0), 400)
    cost = np.array([model.avar_deg2_s2(t) * (t + dead_time_s) for t in grid])
    return float(grid[int(np.argmin(cost))])


def optimal_dwell_white_flicker_s(arw_deg_rts: float, flicker_floor_deg_s: float, dead_time_s: float) -> float:
    """Closed form for white plus flicker noise: minimise ``(N^2/T + F^2)(T + d)``: ``(N/F) sqrt(d)``."""
    if flicker_floor_deg_s <= 0 or dead_time_s <= 0:
        return math.inf
    return arw_deg_rts / flicker_floor_deg_s * math.sqrt(dead_time_s)


@dataclass(frozen=True)
class Schedule:
    """Dwells of a protocol: start times, durations and stage angles (rad, from the stage zero);
    for means taken while turning (carouseling), each one's gain (the mean of ``cos`` over its
    turn) and the turn's direction (+-1; 0 at rest), as :mod:`~gyrocompass.core.estimation.gls`
    models them."""

    starts_s: np.ndarray
    durations_s: np.ndarray
    angles_rad: np.ndarray
    gains: np.ndarray | None = None
    directions: np.ndarray | None = None

    @property
    def ends_s(self) -> np.ndarray:
        """End times of the dwells, s."""
        return self.starts_s + self.durations_s


def dwell_mean_factor(model: NoiseModel, starts_s, durations_s) -> np.ndarray:
    """The lower Cholesky factor of the dwell means' covariance, or, where the model's noise is
    white alone, only its diagonal (a vector: the means' standard deviations; no N x N matrix)."""
    if model.correlated:
        return np.linalg.cholesky(model.dwell_mean_covariance_rad2_s2(starts_s, durations_s))
    return np.sqrt(model.dwell_mean_variances_rad2_s2(starts_s, durations_s))


def cramer_rao_sequence(
    model: NoiseModel, schedule: Schedule, *, psi0_rad: float, amplitude_rad_s: float,
    factor: np.ndarray | None = None,
) -> np.ndarray:
    """CRB on the heading of the stage zero after each dwell of the schedule (rad^2).

    Dwell means ``mu_i = A cos(psi0 + theta_i) + c`` with the noise covariance of
    :meth:`NoiseModel.dwell_mean_covariance_rad2_s2`; unknowns ``psi0`` and ``c``.  The Fisher
    information of every prefix comes from one Cholesky factor of the full covariance (its
    leading blocks are the prefixes' factors): :func:`dwell_mean_factor` of the schedule's times,
    or ``factor`` where the caller has it already (the same times at other angles).  Entries are
    inf until the heading is identifiable.
    """
    L = dwell_mean_factor(model, schedule.starts_s, schedule.durations_s) if factor is None else factor
    psi = psi0_rad + schedule.angles_rad
    gain = np.ones_like(psi) if schedule.gains is None else np.asarray(schedule.gains, dtype=float)
    cols = [-amplitude_rad_s * gain * np.sin(psi), np.ones_like(psi)]
    turned = schedule.directions is not None and np.any(np.asarray(schedule.directions) != 0)
    if turned:  # the turn's own bias, a nuisance where both directions were turned (as gls fits it)
        cols.append(np.asarray(schedule.directions, dtype=float))
    X = np.column_stack(cols)
    W = X / L[:, None] if L.ndim == 1 else linalg.solve_triangular(L, X, lower=True)
    f00 = np.cumsum(W[:, 0] ** 2)
    f01 = np.cumsum(W[:, 0] * W[:, 1])
    f11 = np.cumsum(W[:, 1] ** 2)
    det = f00 * f11 - f01**2
    with np.errstate(divide="ignore", invalid="ignore"):
        crb = np.where(det > 1e-12 * np.maximum(f00 * f11, 1e-300), f11 / det, np.inf)
        if turned:
            f02, f12, f22 = (np.cumsum(W[:, i] * W[:, 2]) for i in (0, 1, 2))
            det_n = f11 * f22 - f12**2
            both = det_n > 1e-9 * np.maximum(f11 * f22, 1e-300)
            # 1 / (f00 - f0n Fnn^-1 fn0), the two nuisances profiled out
            schur = f00 - (f01 * (f22 * f01 - f12 * f02) + f02 * (f11 * f02 - f12 * f01)) / np.where(both, det_n, 1.0)
            ok = both & (schur > 1e-12 * np.maximum(f00, 1e-300))
            crb = np.where(both, np.where(ok, 1.0 / schur, np.inf), crb)
    return crb


def two_position_schedule(dwell_s: float, dead_time_s: float, duration_s: float) -> Schedule:
    """Reversal pairs at stage angles 0 and 180 deg (the seek, once at east), as many as fit."""
    cycle = 2.0 * (dwell_s + dead_time_s)
    k = int(duration_s // cycle)
    if k < 1:
        raise ValueError(f"duration {duration_s:g} s is shorter than one reversal pair ({cycle:g} s)")
    starts = []
    angles = []
    for i in range(k):
        t = i * cycle
        starts += [t, t + dwell_s + dead_time_s]
        angles += [0.0, math.pi]
    return Schedule(np.array(starts), np.full(2 * k, float(dwell_s)), np.array(angles))


#: The first two pairs of ``best``'s quarter-turn start as the bounds model it: at 45 and then 135 deg
#: from east (a typical start; it cannot hold east before it knows where east is), as stage angles
#: of a schedule whose angle 0 puts the axis at east.
QUARTER_TURN_START_RAD = (-math.pi / 4, 3 * math.pi / 4, math.pi / 4, 5 * math.pi / 4)


def with_quarter_turn_start(schedule: Schedule) -> Schedule:
    """The reversal-pair ``schedule`` (held at east) with ``best``'s quarter-turn start in place of
    its first two pairs."""
    angles = schedule.angles_rad.copy()
    n = min(len(QUARTER_TURN_START_RAD), angles.size)
    angles[:n] = QUARTER_TURN_START_RAD[:n]
    return Schedule(schedule.starts_s, schedule.durations_s, angles)


def four_position_schedule(dwell_s: float, dead_time_s: float, duration_s: float) -> Schedule:
    """N, E, S, W dwells, turning 90 deg clockwise each time (section 4.1)."""
    step = dwell_s + dead_time_s
    n = int(duration_s // step)
    if n < 4:
        raise ValueError(f"duration {duration_s:g} s holds fewer than four dwells of {step:g} s")
    i = np.arange(n)
    return Schedule(i * step, np.full(n, float(dwell_s)), (i % 4) * (math.pi / 2))


def sweep_schedule(dwell_s: float, dead_time_s: float, duration_s: float, step_deg: float = 10.0,
                   span_deg: float = 450.0) -> Schedule:
    """The sweep of fig. 6: at every position omega+ then omega- (180 deg away), stepping on.

    Repeats the sweep until the duration is used.
    """
    positions = np.arange(0.0, span_deg + 1e-9, step_deg) * math.pi / 180.0
    step = dwell_s + dead_time_s
    starts, angles = [], []
    t = 0.0
    while True:
        for p in positions:
            if t + 2 * step > duration_s:
                break
            starts += [t, t + step]
            angles += [p, p + math.pi]
            t += 2 * step
        else:
            continue
        break
    if len(starts) < 4:
        raise ValueError(f"duration {duration_s:g} s holds fewer than two sweep positions")
    return Schedule(np.array(starts), np.full(len(starts), float(dwell_s)), np.array(angles))
