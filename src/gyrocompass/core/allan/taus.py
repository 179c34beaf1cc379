"""Averaging-time grids: every tau is a whole number of samples.

A grid is a spec string (``"octave"``, ``"decade"``, ``"10perdecade"``) or an explicit list of
taus in seconds.  Each tau becomes an averaging factor ``m`` (samples); the real tau ``m / fs``
is what every result reports.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np

_PER_DECADE = re.compile(r"^\s*(\d+)\s*per\s*decade\s*$", re.IGNORECASE)


def max_averaging_factor(n_samples: int, order: int) -> int:
    """Largest averaging factor with enough bins for a difference of the given order.

    A deviation built on ``order``-th differences of the phase (2 for the Allan family, 3 for
    the Hadamard family) needs at least ``order + 2`` whole bins, i.e. ``order + 1`` independent
    differences, before its value means anything; beyond that the grid stops.
    """
    return int(n_samples) // (order + 2)


def averaging_factors(
    spec: str | Sequence[float], *, n_samples: int, fs_hz: float, order: int = 2
) -> np.ndarray:
    """Averaging factors (samples per bin) for a grid spec.

    Parameters
    ----------
    spec : str or sequence of float
        ``"octave"`` (1, 2, 4, ...), ``"decade"`` (1, 2, 4, 10, 20, 40, ...), ``"Nperdecade"``
        (N log-spaced points per decade, rounded to distinct whole samples), or a sequence of taus
        in seconds.
    n_samples : int
        Number of rate samples in the recording.
    fs_hz : float
        Sampling rate, Hz.
    order : int
        Difference order of the least demanding requested deviation (2 for ADEV).

    Returns
    -------
    ndarray of int64
        Increasing distinct averaging factors, each ``<= max_averaging_factor``.

    Raises
    ------
    ValueError
        For an unknown spec, a non-positive tau, a tau shorter than one sample, or an explicit tau
        too long for the recording.
    """
    m_max = max_averaging_factor(n_samples, order)
    if m_max < 1:
        raise ValueError(
            f"the recording has {n_samples} samples; at least {order + 2} are needed for any tau"
        )
    if isinstance(spec, str):
        s = spec.strip().lower()
        if s == "octave":
            ms = 2 ** np.arange(0, int(math.floor(math.log2(m_max))) + 1)
        elif s == "decade":
            decade: list[int] = []
            k = 1
            while k <= m_max:
                decade.extend(v for v in (k, 2 * k, 4 * k) if v <= m_max)
                k *= 10
            ms = np.array(decade)
        elif (match := _PER_DECADE.match(s)) is not None:
            per = int(match.group(1))
            if per < 1:
                raise ValueError(f"taus={spec!r}: points per decade must be >= 1")
            top = math.log10(m_max)
            grid = np.logspace(0.0, top, int(math.floor(top * per)) + 1)
            ms = np.unique(np.round(grid).astype(np.int64))
        else:
            raise ValueError(
                f"taus={spec!r} is not a grid; use octave, decade, Nperdecade or a list of seconds"
            )
        return np.asarray(ms, dtype=np.int64)

    taus_s = np.asarray(list(spec), dtype=float)
    if taus_s.size == 0:
        raise ValueError("taus: the list of taus is empty")
    if not np.all(np.isfinite(taus_s)) or np.any(taus_s <= 0):
        bad = [t for t in taus_s.tolist() if not (math.isfinite(t) and t > 0)]
        raise ValueError(f"tau {bad[0]:g} s: every tau must be finite and > 0 s")
    ms = np.round(taus_s * fs_hz).astype(np.int64)
    too_short = taus_s[ms < 1]
    if too_short.size:
        raise ValueError(
            f"tau_s={too_short[0]:g} is shorter than one sample at fs_hz={fs_hz:g} "
            f"(1/fs = {1.0 / fs_hz:g} s)"
        )
    too_long = taus_s[ms > m_max]
    if too_long.size:
        raise ValueError(
            f"tau_s={too_long[0]:g} needs at least {(order + 2) * int(ms[ms > m_max][0])} samples; "
            f"the recording has {n_samples} (longest tau {m_max / fs_hz:g} s)"
        )
    return np.unique(ms)
