"""The tilt of the rotation axis from the accelerometer, and the heading error it causes: the fit
against synthetic readings of a known tilt, and the error bound against the Earth-rate vector
projected on a tilted axis (plain vector geometry, independent of the package's Earth model)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrocompass.core.physics.tilt import fit_axis_tilt, heading_error_bound_deg


def _readings(tilt_deg, toward_deg, angles_deg, offsets=(0.003, -0.002), noise_g=0.0, seed=0):
    """Specific force on an accelerometer on a tilted turntable, from rotated vectors.

    The plate's frame at table angle ``th`` (x along the sensing axis, y to its left, z up) is the
    level frame turned by ``th``; the table's axis leans by ``t`` toward the sensing axis'
    direction at table angle ``phi``, i.e. the plate is rotated by ``t`` about the horizontal axis
    ``up x lean``.  At rest the accelerometer reads the reaction to gravity, ``(0, 0, +1)`` g in
    the level frame, along each of the plate's axes (clockwise table angles: the level frame's
    x at ``th`` is ``(sin th, cos th, 0)`` in east-north-up terms, with ``phi`` measured alike)."""
    rng = np.random.default_rng(seed)
    t, phi = math.radians(tilt_deg), math.radians(toward_deg)
    lean = np.array([math.sin(phi), math.cos(phi), 0.0])
    k = np.cross([0.0, 0.0, 1.0], lean)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    rot = np.eye(3) + math.sin(t) * kx + (1 - math.cos(t)) * kx @ kx
    xs, ys = [], []
    for a in angles_deg:
        th = math.radians(a)
        x_axis = rot @ np.array([math.sin(th), math.cos(th), 0.0])
        y_axis = rot @ np.array([-math.cos(th), math.sin(th), 0.0])
        xs.append(offsets[0] + x_axis[2] + noise_g * rng.standard_normal())
        ys.append(offsets[1] + y_axis[2] + noise_g * rng.standard_normal())
    return xs, ys


def test_a_raised_sensing_axis_reads_positive():
    """Specific force: leaning the axis toward stage angle 0 lowers the sensing axis there (a_x < 0)
    and raises it at 180 (a_x > 0)."""
    xs, _ = _readings(1.0, 0.0, [0.0, 180.0], offsets=(0.0, 0.0))
    assert xs[0] == pytest.approx(-math.sin(math.radians(1.0))) and xs[1] == pytest.approx(math.sin(math.radians(1.0)))


def test_fit_recovers_a_known_tilt_and_the_offsets():
    angles = [0, 90, 180, 270]
    xs, ys = _readings(0.3, 273.0, angles)
    fit = fit_axis_tilt(angles, xs, ys)
    assert fit.tilt_deg == pytest.approx(0.3, rel=1e-4) and fit.toward_stage_deg == pytest.approx(273.0, abs=0.01)
    assert fit.offsets_g == pytest.approx((0.003, -0.002), abs=1e-9)


def test_fit_uncertainty_covers_with_noise():
    angles = np.arange(0, 360, 30)
    inside = 0
    for seed in range(200):
        xs, ys = _readings(0.1, 45.0, angles, noise_g=0.0005, seed=seed)
        fit = fit_axis_tilt(angles, xs, ys)
        inside += abs(fit.tilt_deg - 0.1) <= 2 * fit.tilt_sd_deg
    # a 2-sigma interval covers ~95 %: 180 of 200 passes with probability > 0.99; one covering 80 % fails
    assert inside >= 180, inside


def test_fit_needs_three_angles_and_finite_values():
    with pytest.raises(ValueError, match="three or more distinct"):
        fit_axis_tilt([0, 360, 180], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        fit_axis_tilt([0, 90, 180], [0, math.nan, 0], [0, 0, 0])


@pytest.mark.parametrize("lat", [30.0, 61.449, -45.0])
def test_heading_error_bound_against_vector_geometry(lat):
    """Tilt the axis up by e at east: solve the heading a level gyro would read from the same
    differenced rate, by brute force on the Earth-rate vector."""
    omega = 7.2921150e-5
    e = math.radians(0.2)
    phi = math.radians(lat)
    w_ned = np.array([omega * math.cos(phi), 0.0, -omega * math.sin(phi)])

    def axis(heading, elev):
        return np.array([math.cos(elev) * math.cos(heading), math.cos(elev) * math.sin(heading), -math.sin(elev)])

    # the reversal pair at the true heading 90 deg (east) with the axis raised by e, lowered by e after 180
    diff = w_ned @ axis(math.pi / 2, e) - w_ned @ axis(-math.pi / 2, -e)
    # a level model explains it as 2 Omega cos(lat) cos(psi): solve for psi near 90 deg
    psi = math.acos(diff / (2 * omega * math.cos(phi)))
    err_deg = abs(math.degrees(psi) - 90.0)
    assert err_deg == pytest.approx(heading_error_bound_deg(0.2, lat), rel=2e-3)
