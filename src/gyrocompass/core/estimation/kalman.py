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
    """The update of two states by one or two measurements (what the filters here make), in
    plain floats: the algebra of :func:`kalman_update_runs` written out for one run, since a
    filter makes one update a pair and numpy's per-call cost (nine ``einsum``, 24 us an update)
    was most of a single run's filtering.  The same Joseph form, term for term."""
    p00, p01, p10, p11 = float(P[0, 0]), float(P[0, 1]), float(P[1, 0]), float(P[1, 1])
    R = np.asarray(R, dtype=float)
    if len(H) == 1:
        a0, a1 = float(H[0][0]), float(H[0][1])
        r = float(R.flat[0])
        y0 = float(z[0]) - float(h[0])
        ph0, ph1 = p00 * a0 + p01 * a1, p10 * a0 + p11 * a1  # P H^T
        s = a0 * ph0 + a1 * ph1 + r
        si = 1.0 / s
        k0, k1 = ph0 * si, ph1 * si
        A00, A01, A10, A11 = 1.0 - k0 * a0, -k0 * a1, -k1 * a0, 1.0 - k1 * a1
        kr0, kr1 = k0 * r, k1 * r
        q00, q01 = kr0 * k0, kr0 * k1
        q10, q11 = kr1 * k0, kr1 * k1
        x_new = (float(x[0]) + k0 * y0, float(x[1]) + k1 * y0)
        nis = y0 * si * y0
        innovation, S = [y0], [[s]]
    else:
        a0, a1 = float(H[0][0]), float(H[0][1])
        b0, b1 = float(H[1][0]), float(H[1][1])
        r00, r01, r10, r11 = float(R[0, 0]), float(R[0, 1]), float(R[1, 0]), float(R[1, 1])
        y0, y1 = float(z[0]) - float(h[0]), float(z[1]) - float(h[1])
        pa0, pa1 = p00 * a0 + p01 * a1, p10 * a0 + p11 * a1  # P H^T, its two columns
        pb0, pb1 = p00 * b0 + p01 * b1, p10 * b0 + p11 * b1
        s00, s01 = a0 * pa0 + a1 * pa1 + r00, a0 * pb0 + a1 * pb1 + r01
        s10, s11 = b0 * pa0 + b1 * pa1 + r10, b0 * pb0 + b1 * pb1 + r11
        det = s00 * s11 - s01 * s10
        i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
        k00, k01 = pa0 * i00 + pb0 * i10, pa0 * i01 + pb0 * i11  # K = P H^T S^-1, 2 x 2
        k10, k11 = pa1 * i00 + pb1 * i10, pa1 * i01 + pb1 * i11
        A00, A01 = 1.0 - (k00 * a0 + k01 * b0), -(k00 * a1 + k01 * b1)
        A10, A11 = -(k10 * a0 + k11 * b0), 1.0 - (k10 * a1 + k11 * b1)
        kr00, kr01 = k00 * r00 + k01 * r10, k00 * r01 + k01 * r11
        kr10, kr11 = k10 * r00 + k11 * r10, k10 * r01 + k11 * r11
        q00, q01 = kr00 * k00 + kr01 * k01, kr00 * k10 + kr01 * k11
        q10, q11 = kr10 * k00 + kr11 * k01, kr10 * k10 + kr11 * k11
        x_new = (float(x[0]) + k00 * y0 + k01 * y1, float(x[1]) + k10 * y0 + k11 * y1)
        nis = y0 * (i00 * y0 + i01 * y1) + y1 * (i10 * y0 + i11 * y1)
        innovation, S = [y0, y1], [[s00, s01], [s10, s11]]
    # (I - K H) P (I - K H)^T + K R K^T
    ap00, ap01 = A00 * p00 + A01 * p10, A00 * p01 + A01 * p11
    ap10, ap11 = A10 * p00 + A11 * p10, A10 * p01 + A11 * p11
    P_new = np.array([[ap00 * A00 + ap01 * A01 + q00, ap00 * A10 + ap01 * A11 + q01],
                      [ap10 * A00 + ap11 * A01 + q10, ap10 * A10 + ap11 * A11 + q11]])
    return KalmanUpdate(np.array(x_new), P_new, np.array(innovation), np.array(S), float(nis))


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
