"""One Kalman measurement update, used by every filter in the project and by the covariance
recursions of the predictions.

The update is written once, in Joseph form, which stays symmetric and positive semi-definite
even when a measurement carries no information on a state (the paper's EKF at psi = 0, where
eq. (6) is singular, section 4.2).  It returns the innovation and its covariance with the new
state, so consistency tests (NIS) need no hooks into the filters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KalmanUpdate:
    """Result of :func:`kalman_update`.

    Attributes
    ----------
    x : ndarray, shape (n,)
        Updated state.
    P : ndarray, shape (n, n)
        Updated covariance.
    innovation : ndarray, shape (m,)
        ``z - h``, the measurement minus its prediction.
    S : ndarray, shape (m, m)
        Innovation covariance ``H P H^T + R``.
    nis : float
        Normalised innovation squared ``y^T S^-1 y``; chi-square with ``m`` degrees of freedom
        for a consistent filter.
    """

    x: np.ndarray
    P: np.ndarray
    innovation: np.ndarray
    S: np.ndarray
    nis: float


def kalman_update(x, P, z, h, H, R) -> KalmanUpdate:
    """Fuse measurement ``z`` (predicted ``h``, Jacobian ``H``, noise ``R``) into ``(x, P)``.

    Parameters
    ----------
    x : array_like, shape (n,)
        State before the update.
    P : array_like, shape (n, n)
        Its covariance.
    z : array_like, shape (m,)
        Measurement.
    h : array_like, shape (m,)
        The measurement predicted from ``x`` (for an EKF, the nonlinear model at ``x``).
    H : array_like, shape (m, n)
        Jacobian of the measurement model at ``x``.
    R : array_like, shape (m, m)
        Measurement noise covariance.

    Returns
    -------
    KalmanUpdate
        ``K = P H^T S^-1``, ``x + K y`` and the Joseph form
        ``(I - K H) P (I - K H)^T + K R K^T``.
    """
    x = np.asarray(x, dtype=float)
    P = np.asarray(P, dtype=float)
    if x.shape == (2,) and P.shape == (2, 2) and np.ndim(H) == 2 and len(H) <= 2:
        return _update_small(x, P, z, h, H, R)
    H = np.atleast_2d(np.asarray(H, dtype=float))
    R = np.atleast_2d(np.asarray(R, dtype=float))
    y = np.atleast_1d(np.asarray(z, dtype=float) - np.asarray(h, dtype=float))
    PHt = P @ H.T
    S = H @ PHt + R
    S_inv = _inverse(S)
    K = PHt @ S_inv
    I_KH = np.eye(P.shape[0]) - K @ H
    P_new = I_KH @ P @ I_KH.T + K @ R @ K.T
    nis = float(y @ S_inv @ y)
    return KalmanUpdate(x + K @ y, P_new, y, S, nis)


def _update_small(x: np.ndarray, P: np.ndarray, z, h, H, R) -> KalmanUpdate:
    """The update of two states by one or two measurements (what the filters here make): a batch
    of one through :func:`kalman_update_runs`."""
    m = len(H)
    y = np.array([[float(z[i]) - float(h[i]) for i in range(m)]])
    x_new, P_new, S, nis = kalman_update_runs(x[None], P[None], y, np.asarray(H, dtype=float).reshape(1, m, 2),
                                              np.asarray(R, dtype=float).reshape(m, m))
    return KalmanUpdate(x_new[0], P_new[0], y[0], S[0], float(nis[0]))


def kalman_update_runs(x: np.ndarray, P: np.ndarray, y: np.ndarray, H: np.ndarray, R: np.ndarray):
    """:func:`kalman_update` of two states for a batch of runs at once (a campaign's batched
    engine; a single filter is a batch of one): ``x`` runs x 2, ``P`` runs x 2 x 2, the
    innovations ``y`` runs x m, ``H`` runs x m x 2, one ``R`` (m x m), m = 1 or 2, the covariance
    in Joseph form.  Returns the new ``x`` and ``P``, ``S`` (runs x m x m)
    and the NIS (runs)."""
    m = y.shape[1]
    ph = np.einsum("rab,rib->rai", P, H)  # P H^T, runs x 2 x m
    S = np.einsum("ria,raj->rij", H, ph) + R[None]
    if m == 1:
        si = 1.0 / S
    else:
        det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
        si = np.empty_like(S)
        si[:, 0, 0], si[:, 0, 1] = S[:, 1, 1] / det, -S[:, 0, 1] / det
        si[:, 1, 0], si[:, 1, 1] = -S[:, 1, 0] / det, S[:, 0, 0] / det
    K = np.einsum("rat,rtj->raj", ph, si)  # runs x 2 x m
    A = np.eye(2)[None] - np.einsum("rai,ric->rac", K, H)
    KR = np.einsum("rai,ij->raj", K, R)
    P_new = np.einsum("rab,rbc,rdc->rad", A, P, A) + np.einsum("raj,rcj->rac", KR, K)
    x_new = x + np.einsum("rai,ri->ra", K, y)
    nis = np.einsum("ri,rij,rj->r", y, si, y)
    return x_new, P_new, S, nis


def _inverse(S: np.ndarray) -> np.ndarray:
    """``S^-1``: in closed form for the one- and two-measurement updates every filter here makes."""
    if S.shape == (1, 1):
        return np.array([[1.0 / S[0, 0]]])
    if S.shape == (2, 2):
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        return np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det
    return np.linalg.inv(S)
