"""Earth model: the rotation rate a gyro senses on a rotary stage.

Conventions are those of :mod:`gyrocompass.core.conventions` (heading clockwise from true north).

The Earth's rotation vector in local north-east-down axes is
``Omega_e * [cos(lat), 0, -sin(lat)]``.  A unit sensing axis at heading ``psi`` and elevation
``e`` above the horizontal has NED components ``[cos e cos psi, cos e sin psi, -sin e]``, so it
senses ``Omega_e (cos lat cos e cos psi + sin lat sin e)``.  For a leveled axis (e = 0) this is
eq. (2a) of Iozan et al. 2012; the second term is the vertical Earth rate a tilted axis picks up.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG

#: WGS84 Earth rotation rate (NIMA TR8350.2), rad/s; the paper's Omega_e (section 2).
EARTH_RATE_RAD_S = 7.292115e-5
EARTH_RATE_DEG_S = EARTH_RATE_RAD_S * DEG_PER_RAD

#: Beyond this |latitude| a warning says how little horizontal Earth rate is left.
POLAR_WARNING_LATITUDE_DEG = 80.0


class PolarLatitudeWarning(UserWarning):
    """The horizontal Earth rate is a small fraction of Omega_e at this latitude."""


def check_latitude_deg(latitude_deg: float) -> float:
    """Validate a latitude for gyrocompassing and return it as a float.

    Raises
    ------
    ValueError
        If the latitude is not finite or ``|latitude_deg| >= 90``: at the poles the Earth's
        rotation has no horizontal component and no north direction exists (section 3.1).

    Warns
    -----
    PolarLatitudeWarning
        If ``|latitude_deg| > 80``: the observable rate is below 17 % of Omega_e.
    """
    try:
        lat = float(latitude_deg)
    except (TypeError, ValueError, OverflowError):
        shown = repr(latitude_deg) if len(repr(latitude_deg)) < 40 else repr(latitude_deg)[:37] + "..."
        raise ValueError(f"latitude_deg={shown} is not a number") from None
    if not math.isfinite(lat) or abs(lat) > 90.0:
        raise ValueError(f"latitude_deg={latitude_deg} is outside [-90, 90]")
    if abs(lat) == 90.0:
        raise ValueError(
            f"latitude_deg={latitude_deg} is a pole: the Earth's rotation has no horizontal "
            "component there and no north direction exists"
        )
    if abs(lat) > POLAR_WARNING_LATITUDE_DEG:
        frac = math.cos(lat * RAD_PER_DEG)
        warnings.warn(
            f"latitude {lat!r} deg: a leveled gyro sees only {100 * frac:.2g} % of the Earth rate "
            "here; north finding needs a proportionally better gyro",
            PolarLatitudeWarning,
            stacklevel=2,
        )
    return lat


def horizontal_earth_rate_rad_s(latitude_rad):
    """Horizontal Earth rate ``Omega_e cos(lat)``, rad/s: the amplitude of eq. (2)."""
    return EARTH_RATE_RAD_S * np.cos(latitude_rad)


def observable_rate_rad_s(heading_rad, latitude_rad, *, elevation_rad=0.0):
    """Earth rate sensed by an axis at a heading and elevation, rad/s.

    Parameters
    ----------
    heading_rad : float or array
        Sensing-axis heading from true north, clockwise positive, rad.
    latitude_rad : float or array
        Geodetic latitude, rad.
    elevation_rad : float or array, optional
        Tilt of the sensing axis above the horizontal, rad (0 for a leveled stage).

    Returns
    -------
    float or array
        ``Omega_e (cos(lat) cos(e) cos(psi) + sin(lat) sin(e))``: eq. (2a) of Iozan et al. 2012
        for ``e = 0``; the second term is the vertical Earth rate picked up through the tilt.
    """
    return EARTH_RATE_RAD_S * (
        np.cos(latitude_rad) * np.cos(elevation_rad) * np.cos(heading_rad)
        + np.sin(latitude_rad) * np.sin(elevation_rad)
    )


def two_position_rates_rad_s(heading_rad, latitude_rad, bias_rad_s=0.0):
    """The pair ``(omega_plus, omega_minus)`` of eqs. (2a) and (2b), rad/s.

    ``omega_minus`` is measured after turning the stage by 180 deg; the bias ``b`` enters both
    with the same sign.
    """
    a = horizontal_earth_rate_rad_s(latitude_rad) * np.cos(heading_rad)
    return a + bias_rad_s, -a + bias_rad_s


def differenced_rate_rad_s(omega_plus_rad_s, omega_minus_rad_s):
    """Eq. (3): ``(omega_plus - omega_minus) / 2 = Omega_e cos(lat) cos(psi) + delta_b``."""
    return 0.5 * (np.asarray(omega_plus_rad_s) - np.asarray(omega_minus_rad_s))


def observable_rate_deg_s(heading_deg, latitude_deg, *, elevation_deg=0.0):
    """Degree-edge wrapper of :func:`observable_rate_rad_s`, returning deg/s."""
    return DEG_PER_RAD * observable_rate_rad_s(
        np.asarray(heading_deg) * RAD_PER_DEG,
        np.asarray(latitude_deg) * RAD_PER_DEG,
        elevation_rad=np.asarray(elevation_deg) * RAD_PER_DEG,
    )


def horizontal_earth_rate_deg_s(latitude_deg: float) -> float:
    """``Omega_e cos(lat)`` in deg/s for a validated latitude in degrees."""
    lat = check_latitude_deg(latitude_deg)
    return float(EARTH_RATE_DEG_S * math.cos(lat * RAD_PER_DEG))
