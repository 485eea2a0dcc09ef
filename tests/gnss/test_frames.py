import numpy as np
import pytest

from skyfactor.gnss.frames import ecef_to_enu, ecef_to_llh, el_az, enu_to_ecef, llh_to_ecef, rot_enu_ecef


def test_llh_ecef_reference_values():
    # WGS-84: the equator at the prime meridian is (a, 0, 0); the north pole is (0, 0, b).
    np.testing.assert_allclose(llh_to_ecef([0.0, 0.0, 0.0]), [6378137.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(llh_to_ecef([np.pi / 2, 0.0, 0.0]), [0.0, 0.0, 6356752.314245], atol=1e-5)


@pytest.mark.parametrize(
    "lat_deg,lon_deg,h_m", [(22.3, 114.18, 10.0), (-33.9, 151.2, 2000.0), (89.9, -45, -50.0)]
)
def test_llh_round_trip(lat_deg, lon_deg, h_m):
    llh = np.array([np.deg2rad(lat_deg), np.deg2rad(lon_deg), h_m])
    back = ecef_to_llh(llh_to_ecef(llh))
    np.testing.assert_allclose(back[:2], llh[:2], atol=1e-12)
    assert abs(back[2] - h_m) < 1e-6


def test_enu_round_trip_and_orthonormal_rotation():
    origin = llh_to_ecef([np.deg2rad(22.3), np.deg2rad(114.18), 5.0])
    pts = origin + np.array([[100.0, -50.0, 20.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(enu_to_ecef(ecef_to_enu(pts, origin), origin), pts, atol=1e-6)
    r = rot_enu_ecef(0.3, 1.2)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-15)


def test_el_az_of_points_north_and_up():
    lat, lon = np.deg2rad(35.0), np.deg2rad(137.0)
    rx = llh_to_ecef([lat, lon, 0.0])
    north_up = enu_to_ecef(np.array([[0.0, 1e6, 1e6], [1e6, 0.0, 0.0], [0.0, 0.0, 2e7]]), rx)
    el, az = el_az(rx, north_up)
    np.testing.assert_allclose(np.rad2deg(el), [45.0, 0.0, 90.0], atol=1e-9)
    np.testing.assert_allclose(np.rad2deg(az[:2]), [0.0, 90.0], atol=1e-9)
