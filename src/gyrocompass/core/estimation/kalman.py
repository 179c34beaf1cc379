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
    if x.shape == (2,) and P.shape == (2, 2) and np.ndim(H) == 2 and len(H) == 1:
        return _update_2x1(x, P, float(z[0]) - float(h[0]), H, R)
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


def _update_2x1(x: np.ndarray, P: np.ndarray, y: float, H, R) -> KalmanUpdate:
    """The same update written out for two states and one measurement (the filters' commonest
    case), in plain floats: numpy's call overhead dominates matrices this small."""
    h0, h1 = float(H[0][0]), float(H[0][1])
    r = float(np.asarray(R).reshape(-1)[0])
    p00, p01, p10, p11 = float(P[0, 0]), float(P[0, 1]), float(P[1, 0]), float(P[1, 1])
    ph0, ph1 = p00 * h0 + p01 * h1, p10 * h0 + p11 * h1  # P H^T
    s = h0 * ph0 + h1 * ph1 + r
    k0, k1 = ph0 / s, ph1 / s
    # Joseph form (I - K H) P (I - K H)^T + K R K^T
    a00, a01, a10, a11 = 1.0 - k0 * h0, -k0 * h1, -k1 * h0, 1.0 - k1 * h1
    b00, b01 = a00 * p00 + a01 * p10, a00 * p01 + a01 * p11
    b10, b11 = a10 * p00 + a11 * p10, a10 * p01 + a11 * p11
    n00 = b00 * a00 + b01 * a01 + k0 * r * k0
    n01 = b00 * a10 + b01 * a11 + k0 * r * k1
    n10 = b10 * a00 + b11 * a01 + k1 * r * k0
    n11 = b10 * a10 + b11 * a11 + k1 * r * k1
    x_new = np.array([x[0] + k0 * y, x[1] + k1 * y])
    return KalmanUpdate(x_new, np.array([[n00, n01], [n10, n11]]), np.array([y]), np.array([[s]]), y * y / s)


def _inverse(S: np.ndarray) -> np.ndarray:
    """``S^-1``: in closed form for the one- and two-measurement updates every filter here makes."""
    if S.shape == (1, 1):
        return np.array([[1.0 / S[0, 0]]])
    if S.shape == (2, 2):
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        return np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det
    return np.linalg.inv(S)
