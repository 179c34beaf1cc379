"""A gyro's bias written apart from the package's simulators, for statistical tests.

The package simulates flicker (1/f) noise as a sum of Gauss-Markov processes and its estimators
are modelled on that sum; a coverage claim checked only on it shares its assumptions.  Here the
flicker comes from spectral synthesis instead: IEEE Std 952-1997 (annex C) writes flicker's
two-sided power spectral density ``B^2 / (2 pi f)`` for the bias-instability coefficient ``B``,
with ``sigma^2(tau) = 4 int S(f) sin^4(pi f tau) / (pi f tau)^2 df`` and so an Allan deviation floor
``sqrt(2 ln 2 / pi) B = 0.664 B``; as a one-sided density that is ``S(f) = B^2 / (pi f)``, here from
``1 / L`` to 0.5 Hz on a 1-s grid of length ``L``, drawn as random Fourier coefficients of that variance and transformed
back.  White noise (the angle random walk ``N``) is added to each dwell's mean as its exact
variance ``N^2 / T``; the temperature follows a profile of its own (a warm-up and a slow swing)
through a coefficient the estimators are not told.

Nothing here imports the package.
"""

from __future__ import annotations

import math

import numpy as np

#: Allan deviation floor of flicker noise per unit of the bias-instability coefficient B (IEEE 952).
FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)


def flicker_series(rng: np.random.Generator, b_deg_s: float, n_s: int) -> np.ndarray:
    """``n_s`` one-second samples (deg/s) of flicker noise of coefficient ``b_deg_s`` (a power
    of two is fastest)."""
    k = np.arange(n_s // 2 + 1)
    f = k / float(n_s)  # Hz, at 1 s spacing
    psd = np.zeros_like(f)
    psd[1:] = b_deg_s**2 / (math.pi * f[1:])  # one-sided
    psd[-1] = 0.0 if n_s % 2 == 0 else psd[-1]  # no power at Nyquist for an even length
    # numpy's irfft: x_n = (1/N) sum c_k e^{2 pi i k n / N}; E|c_k|^2 = S(f_k) N / 2 makes the
    # variance sum S(f_k) df, the one-sided density's integral
    scale = np.sqrt(psd * n_s / 2.0)
    c = scale * (rng.standard_normal(k.size) + 1j * rng.standard_normal(k.size)) / math.sqrt(2.0)
    return np.fft.irfft(c, n=n_s)


def temperature_c(t_s) -> np.ndarray:
    """The lab's temperature: 21 degC, a 3-degC warm-up over 40 min, a 0.5-degC swing every 3 h."""
    t = np.asarray(t_s, dtype=float)
    return 21.0 + 3.0 * (1.0 - np.exp(-t / 2400.0)) + 0.5 * np.sin(2.0 * math.pi * t / 10800.0)


def adev_at(x: np.ndarray, m: int) -> float:
    """Overlapping Allan deviation of 1-s rate samples at tau = m s (the textbook sum)."""
    phase = np.concatenate(([0.0], np.cumsum(x)))
    d = phase[2 * m :] - 2.0 * phase[m:-m] + phase[: -2 * m]
    return float(np.sqrt(np.mean(d**2) / (2.0 * m * m)))
