"""The sweep's sine fit says an honest 2-sigma when it estimates its noise from few pairs.

Differenced rates at quadrature (and at ten) stage angles are drawn here, from the geometry alone:
``2 A cos(psi0 + theta)`` plus Gaussian noise, no package simulator.  The fit's noise comes from
its residuals, so its interval is Student's, not the normal's: with four pairs and two unknowns,
twice the residual-based sigma covers the truth in 2 / sqrt(6) = 81.6 % of runs.

Counts from the binomial: with 2000 runs an interval that covers 95.45 % has 1876 to 1937 inside
with probability 0.9990; one that covers 91.9 % (the normal's 2 sigma at eight degrees of
freedom, the closest of the wrong answers) has at most 1875 inside with probability 0.9993.
Before the widening: 1641 and 1856 inside.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrocompass.core.estimation.quadrant import fit_sine

RUNS, LOW, HIGH = 2000, 1876, 1937
A_RAD_S = 2 * 7.2921e-5 * math.cos(math.radians(45.0))  # a pair's amplitude: twice the horizontal Earth rate


@pytest.mark.parametrize("positions", [4, 10])
def test_two_sigma_covers_95_percent_with_few_positions(positions):
    rng = np.random.default_rng(positions)
    theta = np.arange(positions) * 2 * math.pi / positions
    sd = 0.08 * A_RAD_S  # about 3 deg of heading: the fit is near linear
    inside = 0
    for _ in range(RUNS):
        psi0 = rng.uniform(-math.pi, math.pi)
        z = A_RAD_S * np.cos(psi0 + theta) + sd * rng.standard_normal(positions)
        fit = fit_sine(theta, z, offset=False)
        err = (fit.psi0_rad - psi0 + math.pi) % (2 * math.pi) - math.pi
        inside += abs(err) <= 2 * math.sqrt(fit.psi0_var_rad2)
    assert LOW <= inside <= HIGH, inside


def test_a_known_noise_is_not_widened():
    theta = np.arange(4) * math.pi / 2
    z = A_RAD_S * np.cos(0.3 + theta)
    fit = fit_sine(theta, z, sigma_rad_s=1e-6, offset=False)
    # with sigma given: var(psi0) = sigma^2 / (A^2 sum sin^2) = sigma^2 / (2 A^2), nothing more
    assert fit.psi0_var_rad2 == pytest.approx(1e-12 / (2 * A_RAD_S**2), rel=1e-9)
