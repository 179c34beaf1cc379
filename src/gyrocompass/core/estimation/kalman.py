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
    """The same update written out for two states and one or two measurements (what the filters
    here make), in plain floats: numpy's call overhead dominates matrices this small."""
    m = len(H)
    Hl = [[float(H[i][0]), float(H[i][1])] for i in range(m)]
    Rl = np.asarray(R, dtype=float).reshape(m, m).tolist()
    p = [[float(P[0, 0]), float(P[0, 1])], [float(P[1, 0]), float(P[1, 1])]]
    y = [float(z[i]) - float(h[i]) for i in range(m)]
    ph = [[p[r][0] * Hl[i][0] + p[r][1] * Hl[i][1] for i in range(m)] for r in range(2)]  # P H^T, 2 x m
    s = [[Hl[i][0] * ph[0][j] + Hl[i][1] * ph[1][j] + Rl[i][j] for j in range(m)] for i in range(m)]
    if m == 1:
        si = [[1.0 / s[0][0]]]
    else:
        det = s[0][0] * s[1][1] - s[0][1] * s[1][0]
        si = [[s[1][1] / det, -s[0][1] / det], [-s[1][0] / det, s[0][0] / det]]
    k = [[sum(ph[r][t] * si[t][j] for t in range(m)) for j in range(m)] for r in range(2)]  # 2 x m
    a = [[(1.0 if r == c else 0.0) - sum(k[r][i] * Hl[i][c] for i in range(m)) for c in range(2)] for r in range(2)]
    ap = [[a[r][0] * p[0][c] + a[r][1] * p[1][c] for c in range(2)] for r in range(2)]
    kr = [[sum(k[r][i] * Rl[i][j] for i in range(m)) for j in range(m)] for r in range(2)]
    pn = [[ap[r][0] * a[c][0] + ap[r][1] * a[c][1] + sum(kr[r][j] * k[c][j] for j in range(m)) for c in range(2)]
          for r in range(2)]
    x_new = np.array([float(x[0]) + sum(k[0][i] * y[i] for i in range(m)),
                      float(x[1]) + sum(k[1][i] * y[i] for i in range(m))])
    nis = sum(y[i] * si[i][j] * y[j] for i in range(m) for j in range(m))
    return KalmanUpdate(x_new, np.array(pn), np.array(y), np.array(s), nis)


def _inverse(S: np.ndarray) -> np.ndarray:
    """``S^-1``: in closed form for the one- and two-measurement updates every filter here makes."""
    if S.shape == (1, 1):
        return np.array([[1.0 / S[0, 0]]])
    if S.shape == (2, 2):
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        return np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det
    return np.linalg.inv(S)
