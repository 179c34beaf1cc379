"""The noise of a dwell's mean, drawn exactly, dwell after dwell.

A dwell-based experiment only ever uses the means of its dwells.  Under the gyro model of
:mod:`gyrocompass.core.physics.gyro_model` those means are jointly Gaussian (apart from the deterministic
terms), and every correlated part of the bias is a Markov process: each flicker component and
the Gauss-Markov wander an Ornstein-Uhlenbeck process ``dx = -x/tau dt + sqrt(2 s^2/tau) dW`` of
stationary variance ``s^2``, the rate random walk a Brownian motion of intensity ``K^2``.  So the
next dwell's mean and the states at its end follow, given the states at its start, a Gaussian
whose moments are known in closed form; sampling them one dwell at a time draws the whole run
from the model's joint distribution, whatever the dwell times (which a closed loop decides as it
goes), at the cost of a few numbers per dwell instead of every 1-kHz sample.

For an OU process over an interval ``T`` from ``x0`` (``a = exp(-T/tau)``):

- ``E[x_T] = a x0``, ``Var[x_T] = s^2 (1 - a^2)``;
- the mean ``m`` over the interval: ``E[m] = x0 tau (1 - a) / T``,
  ``Var[m] = s^2 [(2 tau/T)(1 - (tau/T)(1 - a)) - (tau (1 - a)/T)^2]`` (the stationary variance of
  a dwell mean, as in :meth:`~gyrocompass.core.estimation.noise_model.NoiseModel.dwell_mean_covariance_rad2_s2`,
  less what ``x0`` explains);
- ``Cov[m, x_T] = s^2 tau (1 - a)^2 / T``.

For the random walk from ``b0``: ``m = b0 + u``, ``b_T = b0 + w`` with ``Var u = K^2 T / 3``,
``Var w = K^2 T`` and ``Cov(u, w) = K^2 T / 2``.  The white part of the mean (angle random walk
and dithered quantisation) is independent, of variance ``N^2 / T + q^2 / (12 n)``.
"""

from __future__ import annotations

import numpy as np


def ou_gap(tau_s: np.ndarray, var: np.ndarray, gap_s) -> tuple[np.ndarray, np.ndarray]:
    """Transition of OU states over a gap without averaging: ``(a, innovation sd)``."""
    a = np.exp(-gap_s / tau_s)
    return a, np.sqrt(var * (1.0 - a * a))


def ou_dwell(tau_s: np.ndarray, var: np.ndarray, dwell_s):
    """Moments of (mean over a dwell, state at its end) given the state at its start.

    Returns
    -------
    a : ndarray
        ``E[x_T | x0] = a x0``.
    c : ndarray
        ``E[m | x0] = c x0``.
    l11, l21, l22 : ndarray
        The Cholesky factor of the conditional covariance of ``(m, x_T)``:
        ``m = c x0 + l11 z1``, ``x_T = a x0 + l21 z1 + l22 z2`` for independent standard normals.
    """
    T = dwell_s if isinstance(dwell_s, np.ndarray) else float(dwell_s)  # an array: a batch of runs' dwells
    r = tau_s / T
    a = np.exp(-T / tau_s)
    c = r * (1.0 - a)
    v_m = var * (2.0 * r * (1.0 - r * (1.0 - a)) - c * c)
    v_x = var * (1.0 - a * a)
    c_mx = var * r * (1.0 - a) ** 2
    v_m = np.maximum(v_m, 0.0)
    l11 = np.sqrt(v_m)
    l21 = np.where(l11 > 0, c_mx / np.where(l11 > 0, l11, 1.0), 0.0)
    l22 = np.sqrt(np.maximum(v_x - l21 * l21, 0.0))
    return a, c, l11, l21, l22


def walk_dwell(k2: float, dwell_s):
    """Cholesky factor ``(l11, l21, l22)`` of (mean - b0, b_T - b0) for a random walk of intensity ``k2``."""
    if isinstance(dwell_s, np.ndarray):  # a batch of runs' dwells
        Ts = dwell_s
        u_var, w_var, cov = k2 * Ts / 3.0, k2 * Ts, k2 * Ts / 2.0
        m11 = np.sqrt(u_var)
        m21 = np.where(m11 > 0, cov / np.where(m11 > 0, m11, 1.0), 0.0)
        return m11, m21, np.sqrt(np.maximum(w_var - m21 * m21, 0.0))
    T = float(dwell_s)
    v_u, v_w, c = k2 * T / 3.0, k2 * T, k2 * T / 2.0
    l11 = float(np.sqrt(v_u))
    l21 = c / l11 if l11 > 0 else 0.0
    return l11, l21, float(np.sqrt(max(v_w - l21 * l21, 0.0)))
