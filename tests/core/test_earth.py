import math
import warnings

import numpy as np
import pytest

from gyrocompass.core.physics import earth
from gyrocompass.core.conventions import wrap_deg_180, wrap_deg_360, rate_to_deg_s


def test_earth_rate_is_wgs84():
    assert earth.EARTH_RATE_RAD_S == 7.292115e-5
    assert earth.EARTH_RATE_DEG_S == pytest.approx(4.178e-3, rel=1e-3)  # paper, section 2


def test_observable_rate_at_tampere_matches_paper():
    # paper 4.1: the theoretical observable value at 61.449 N is 1.997e-3 deg/s
    assert earth.horizontal_earth_rate_deg_s(61.449) == pytest.approx(1.997e-3, abs=5e-7)
    assert earth.observable_rate_deg_s(0.0, 61.449) == pytest.approx(1.997e-3, abs=5e-7)


@pytest.mark.parametrize("heading_deg", [0.0, 37.0, 90.0, 180.0, 271.0])
def test_reversal_difference_cancels_bias(heading_deg):
    lat = math.radians(45.0)
    psi = math.radians(heading_deg)
    wp, wm = earth.two_position_rates_rad_s(psi, lat, bias_rad_s=3e-3)
    diff = earth.differenced_rate_rad_s(wp, wm)
    assert diff == pytest.approx(earth.EARTH_RATE_RAD_S * math.cos(lat) * math.cos(psi), abs=1e-15)


def test_east_and_west_sense_nothing_north_and_south_opposite():
    assert earth.observable_rate_deg_s(90.0, 30.0) == pytest.approx(0.0, abs=1e-18)
    assert earth.observable_rate_deg_s(270.0, 30.0) == pytest.approx(0.0, abs=1e-18)
    assert earth.observable_rate_deg_s(180.0, 30.0) == pytest.approx(-earth.observable_rate_deg_s(0.0, 30.0))


def test_tilt_pickup_sign_and_size():
    # An axis raised above the horizon in the northern hemisphere points partly along the
    # Earth's axis (which rises above the northern horizon): it senses +Omega_e sin(lat) sin(e).
    lat, e = 61.449, 0.5
    east = earth.observable_rate_deg_s(90.0, lat, elevation_deg=e)
    expected = earth.EARTH_RATE_DEG_S * math.sin(math.radians(lat)) * math.sin(math.radians(e))
    assert east == pytest.approx(expected, rel=1e-12)
    assert east > 0
    south_hemisphere = earth.observable_rate_deg_s(90.0, -lat, elevation_deg=e)
    assert south_hemisphere == pytest.approx(-expected, rel=1e-12)


@pytest.mark.parametrize("lat", [90.0, -90.0, 91.0, float("nan"), float("inf")])
def test_impossible_latitudes_are_errors(lat):
    with pytest.raises(ValueError, match="latitude_deg"):
        earth.check_latitude_deg(lat)


def test_polar_latitude_warns_with_reason():
    with pytest.warns(earth.PolarLatitudeWarning, match="sees only"):
        earth.check_latitude_deg(85.0)
    # a latitude a hair off the pole is shown as given, with the share it leaves (cos 89.99999 deg
    # = 1.745e-7), not rounded to "latitude 90 deg ... 0.0 %"
    with pytest.warns(earth.PolarLatitudeWarning, match=r"latitude 89\.99999 deg: .* only 1\.7e-05 % "):
        earth.check_latitude_deg(89.99999)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        earth.check_latitude_deg(61.449)


def test_wrapping_and_units():
    assert wrap_deg_180(190.0) == pytest.approx(-170.0)
    assert wrap_deg_360(-10.0) == pytest.approx(350.0)
    assert rate_to_deg_s(np.array([3600.0]), "deg/h")[0] == pytest.approx(1.0)
    assert rate_to_deg_s(1.0, "rad/s") == pytest.approx(57.29577951308232)
    with pytest.raises(ValueError, match="units"):
        rate_to_deg_s(1.0, "furlong/fortnight")
