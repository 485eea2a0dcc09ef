import math

import numpy as np

from skyfactor.gnss.atmosphere import (
    KLOBUCHAR_DEFAULT,
    iono_scale_to,
    klobuchar_l1_delay_m,
    saastamoinen_delay_m,
)
from skyfactor.gnss.constants import FREQ_B1I_HZ

ALPHA_BETA = np.array(
    [9.3132e-09, 1.4901e-08, -5.9605e-08, -1.1921e-07, 8.8064e04, 4.9152e04, -1.3107e05, -3.2768e05]
)


def klobuchar_reference(ion, lat, lon, el, az, tow):
    """IS-GPS-200 Figure 20-4, step by step in semicircles, written independently with the math module."""
    e = el / math.pi
    psi = 0.0137 / (e + 0.11) - 0.022
    phi_i = lat / math.pi + psi * math.cos(az)
    phi_i = max(-0.416, min(0.416, phi_i))
    lam_i = lon / math.pi + psi * math.sin(az) / math.cos(phi_i * math.pi)
    phi_m = phi_i + 0.064 * math.cos((lam_i - 1.617) * math.pi)
    t = (4.32e4 * lam_i + tow) % 86400.0
    amp = max(0.0, sum(ion[n] * phi_m**n for n in range(4)))
    per = max(72000.0, sum(ion[4 + n] * phi_m**n for n in range(4)))
    x = 2 * math.pi * (t - 50400.0) / per
    f = 1.0 + 16.0 * (0.53 - e) ** 3
    t_iono = f * (5e-9 + amp * (1 - x * x / 2 + x**4 / 24)) if abs(x) < 1.57 else f * 5e-9
    return t_iono * 299792458.0


def test_klobuchar_matches_icd_algorithm_at_several_geometries():
    lat, lon = math.radians(22.30), math.radians(114.18)
    for el_deg, az_deg, tow in [
        (40.2, 322.1, 45874.0),
        (15.0, 90.0, 20000.0),
        (80.0, 200.0, 86400.0 * 3 + 50000),
    ]:
        got = klobuchar_l1_delay_m(
            ALPHA_BETA, lat, lon, np.array([math.radians(el_deg)]), np.array([math.radians(az_deg)]), tow
        )[0]
        want = klobuchar_reference(ALPHA_BETA, lat, lon, math.radians(el_deg), math.radians(az_deg), tow)
        assert abs(got - want) < 1e-9


def test_klobuchar_night_floor_and_obliquity():
    # At night the vertical delay is the 5 ns floor; slant = obliquity factor * 5 ns * c.
    lat, lon = 0.0, 0.0
    z = klobuchar_l1_delay_m(ALPHA_BETA, lat, lon, np.array([np.pi / 2]), np.array([0.0]), 0.0)[0]
    assert abs(z - 299792458.0 * 5e-9 * (1 + 16 * (0.53 - 0.5) ** 3)) < 1e-9
    low = klobuchar_l1_delay_m(ALPHA_BETA, lat, lon, np.array([np.deg2rad(5.0)]), np.array([0.0]), 0.0)[0]
    assert 2.5 < low / z < 3.5  # the obliquity factor near the horizon is about 3


def test_klobuchar_defaults_when_coefficients_missing_and_horizon_zero():
    a = klobuchar_l1_delay_m(None, 0.4, 2.0, np.array([0.5]), np.array([1.0]), 50000.0)
    b = klobuchar_l1_delay_m(KLOBUCHAR_DEFAULT, 0.4, 2.0, np.array([0.5]), np.array([1.0]), 50000.0)
    assert a[0] == b[0] > 0.0
    assert klobuchar_l1_delay_m(ALPHA_BETA, 0.4, 2.0, np.array([-0.1]), np.array([1.0]), 50000.0)[0] == 0.0


def test_iono_frequency_scaling_beidou_b1i():
    assert abs(iono_scale_to(FREQ_B1I_HZ) - (1575.42 / 1561.098) ** 2) < 1e-12


def test_saastamoinen_reference_values():
    # Zenith hydrostatic delay at sea level with 1013.25 hPa is 2.2768e-3 * 1013.25 / (1 - 0.00266 cos 2 phi) m.
    lat = math.radians(45.0)
    zen = saastamoinen_delay_m(lat, 0.0, np.array([np.pi / 2]), humidity=0.0)[0]
    assert abs(zen - 0.0022768 * 1013.25) < 1e-6
    wet = saastamoinen_delay_m(lat, 0.0, np.array([np.pi / 2]), humidity=0.7)[0] - zen
    assert 0.05 < wet < 0.25  # wet part at 15 deg C, 70 % humidity is about 0.1-0.2 m
    # Mapping 1/sin(el): 30 degrees doubles the zenith delay.
    d30 = saastamoinen_delay_m(lat, 0.0, np.array([np.deg2rad(30.0)]), humidity=0.0)[0]
    assert abs(d30 - 2 * zen) < 1e-9
    # Height lowers it; out-of-range heights and negative elevations give 0.
    assert saastamoinen_delay_m(lat, 2000.0, np.array([np.pi / 2]))[0] < 0.85 * zen
    assert saastamoinen_delay_m(lat, 2e4, np.array([np.pi / 2]))[0] == 0.0
    assert saastamoinen_delay_m(lat, 0.0, np.array([-0.1]))[0] == 0.0
