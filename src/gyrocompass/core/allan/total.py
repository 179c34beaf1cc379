"""Total deviation (TOTDEV) of a rate record, and its equivalent degrees of freedom.

NIST SP 1065 section 5.2.11: the phase ``x`` (the integrated rate) is extended at both ends by
reflection, ``x*_{1-j} = 2 x_1 - x_{1+j}`` and ``x*_{N+j} = 2 x_N - x_{N-j}`` for ``j = 1 ..
N - 2``, and

``Totvar(tau) = 1 / (2 tau^2 (N - 2)) sum_{i=2}^{N-1} (x*_{i-m} - 2 x*_i + x*_{i+m})^2``

with ``tau = m tau0`` and ``N`` phase points.  The reflection lets every point take part at long
taus, which makes the estimate steadier there than the overlapping ADEV.  Its EDF
(SP 1065 table 11, from Howe and Greenhall): ``b (T / tau) - c`` with ``T`` the record length,
``(b, c)`` = (1.50, 0) for white rate noise, (1.17, 0.22) flicker, (0.93, 0.36) random walk;
for the phase noises the overlapping ADEV's EDF is used, as SP 1065 advises.
"""

from __future__ import annotations

import numpy as np

#: SP 1065 table 11: (b, c) of the TOTDEV EDF by the rate's noise exponent alpha.
TOTDEV_EDF_BC = {0: (1.50, 0.0), -1: (1.17, 0.22), -2: (0.93, 0.36)}


def totdev_values(rate: np.ndarray, fs_hz: float, ms) -> np.ndarray:
    """TOTDEV at averaging factors ``ms`` (NaN where ``m`` exceeds ``N - 2`` phase points)."""
    y = np.asarray(rate, dtype=np.float64)
    tau0 = 1.0 / fs_hz
    x = np.concatenate(([0.0], np.cumsum(y - y.mean()) * tau0))
    n = x.size
    left = 2 * x[0] - x[1 : n - 1][::-1]  # x*_{1-j}, j = N-2 .. 1
    right = 2 * x[-1] - x[-2:0:-1]  # x*_{N+j}, j = 1 .. N-2
    ext = np.concatenate((left, x, right))
    off = left.size  # ext[off + i] = x_i (0-based)
    out = np.full(len(ms), np.nan)
    centre = np.arange(1, n - 1) + off  # i = 2 .. N-1 (1-based)
    for k, m in enumerate(ms):
        m = int(m)
        if m < 1 or m > n - 2:
            continue
        d = ext[centre - m] - 2 * ext[centre] + ext[centre + m]
        out[k] = np.sqrt(np.dot(d, d) / (2.0 * (m * tau0) ** 2 * (n - 2)))
    return out


def totdev_edf(alpha: int, m: int, n_samples: int, fallback: float) -> float:
    """EDF of TOTDEV at ``tau = m tau0`` for ``n_samples`` rate samples (``fallback`` for the
    phase noises)."""
    bc = TOTDEV_EDF_BC.get(int(alpha))
    if bc is None:
        return fallback
    b, c = bc
    return max(1.0, b * (n_samples / m) - c)
