"""Compiled per-sample loops of the simulated gyro (numba, no GIL)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True)
def gyro_samples(white, sigma_w, osr, rate_in, slow, j_base, k0, decim, lp, order, alpha, sf_pos, sf_neg, nl, lsb, rng, out):
    """Fill ``out`` with output samples ``k0 .. k0+len(out)-1``; updates the low-pass states ``lp``.

    The sensor runs ``osr`` internal samples per output sample and averages them (its decimation
    filter); ``white`` holds ``osr`` N(0, 1) draws per output sample, scaled by ``sigma_w``.
    ``rate_in`` is the true input rate per output sample (or one value for all); ``slow`` holds
    the slow bias at low-rate indices from ``j_base``, linearly interpolated between low-rate
    samples ``decim`` output samples apart.
    """
    n = out.size
    const_in = rate_in.size == 1
    x0 = rate_in[0]
    inv_d = 1.0 / decim
    inv_osr = 1.0 / osr
    s1 = lp[0]
    s2 = lp[1]
    for t in range(n):
        k = k0 + t
        j = k // decim
        frac = (k - j * decim) * inv_d
        i = j - j_base
        b = slow[i] + (slow[i + 1] - slow[i]) * frac
        x = x0 if const_in else rate_in[t]
        if x >= 0.0:
            xs = x * (1.0 + sf_pos) + nl * x * x
        else:
            xs = x * (1.0 + sf_neg) - nl * x * x
        acc = 0.0
        for r in range(osr):
            s1 = alpha * s1 + (1.0 - alpha) * (xs + sigma_w * white[t * osr + r])
            if order == 2:
                s2 = alpha * s2 + (1.0 - alpha) * s1
                acc += s2
            else:
                acc += s1
        y = acc * inv_osr + b
        if lsb > 0.0:
            y = math.floor(y / lsb + 0.5) * lsb
        if y > rng:
            y = rng
        elif y < -rng:
            y = -rng
        out[t] = y
    lp[0] = s1
    lp[1] = s2


@njit(cache=True, nogil=True)
def slow_bias(draws, a, innov_sd, states, rrw_step_sd, rrw_state, out):
    """Advance the flicker (Gauss-Markov sum) and rate random walk at the low rate.

    ``draws`` has one row per low-rate sample: one column per flicker component, then one for
    the random walk.  Writes the flicker + random-walk sum into ``out``; returns the walk state
    (the component states are updated in place).
    """
    n_comp = a.size
    for r in range(out.size):
        s = 0.0
        for c in range(n_comp):
            states[c] = a[c] * states[c] + innov_sd[c] * draws[r, c]
            s += states[c]
        rrw_state += rrw_step_sd * draws[r, n_comp]
        out[r] = s + rrw_state
    return rrw_state


@njit(cache=True, nogil=True)
def ou_dwell_steps(x, a_gap, innov_gap, z_gap, a, c, l11, l21, l22, z1, z2, out):
    """Propagate every run's Gauss-Markov states (runs x K) over a gap, then over a dwell, and
    write the dwell mean of their sum into ``out`` (:mod:`gyrocompass.core.physics.dwell_noise`);
    the coefficients are runs x K, or 1 x K for all runs alike.  ``x`` is updated in place."""
    one = a.shape[0] == 1
    for r in range(x.shape[0]):
        q = 0 if one else r
        g = 0 if a_gap.shape[0] == 1 else r
        m = 0.0
        for i in range(x.shape[1]):
            xi = a_gap[g, i] * x[r, i] + innov_gap[g, i] * z_gap[r, i]
            m += c[q, i] * xi + l11[q, i] * z1[r, i]
            x[r, i] = a[q, i] * xi + l21[q, i] * z1[r, i] + l22[q, i] * z2[r, i]
        out[r] = m
