"""Heading factor: zero at the true direction, Jacobian against the numerical derivative, off when slow."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from gtsam.utils.numerical_derivative import numericalDerivative11

from skyfactor.errors import ConfigError
from skyfactor.factors.doppler import velocity_key
from skyfactor.factors.heading import heading_factor, wrap_angle_rad
from skyfactor.gnss.frames import rot_enu_ecef

ROT = rot_enu_ecef(np.deg2rad(22.3), np.deg2rad(114.18))
KV = velocity_key(3)


def v_ecef(east: float, north: float, up: float = 0.0) -> np.ndarray:
    return ROT.T @ np.array([east, north, up])


def error_at(f: gtsam.CustomFactor, v: np.ndarray) -> np.ndarray:
    values = gtsam.Values()
    values.insert(KV, v)
    return np.asarray(f.unwhitenedError(values))


@pytest.mark.parametrize("heading_deg", [0.0, 45.0, 179.0, 181.0, 270.0, 359.5])
def test_zero_error_along_heading_and_wraps(heading_deg: float) -> None:
    h = np.deg2rad(heading_deg)
    f = heading_factor(KV, h, np.deg2rad(2.0), ROT)
    assert error_at(f, v_ecef(8.0 * np.sin(h), 8.0 * np.cos(h), 0.3))[0] == pytest.approx(0.0, abs=1e-12)
    # 10 degrees to the right of the heading, even across north.
    h2 = h + np.deg2rad(10.0)
    assert error_at(f, v_ecef(8.0 * np.sin(h2), 8.0 * np.cos(h2)))[0] == pytest.approx(np.deg2rad(10.0))


@pytest.mark.parametrize("v_en", [(5.0, 3.0), (-2.0, 7.0), (-4.0, -4.0), (0.5, -9.0)])
def test_jacobian_matches_numerical_derivative(v_en: tuple[float, float]) -> None:
    f = heading_factor(KV, np.deg2rad(30.0), np.deg2rad(2.0), ROT)
    v = v_ecef(*v_en, 0.7)
    values = gtsam.Values()
    values.insert(KV, v)
    jac = f.linearize(values).jacobian()[0] * np.deg2rad(2.0)  # un-whiten: A = J / sigma
    num = numericalDerivative11(lambda x: error_at(f, x), v, delta=1e-6)
    np.testing.assert_allclose(jac, num, rtol=1e-6, atol=1e-9)


def test_off_below_min_speed() -> None:
    f = heading_factor(KV, np.deg2rad(30.0), np.deg2rad(2.0), ROT, min_speed_mps=1.0)
    v = v_ecef(-0.6, -0.5, 3.0)  # 0.78 m/s horizontal (opposite the heading), vertical does not count
    values = gtsam.Values()
    values.insert(KV, v)
    assert error_at(f, v)[0] == 0.0
    assert np.all(f.linearize(values).jacobian()[0] == 0.0)


def test_wrap_angle() -> None:
    np.testing.assert_allclose(
        wrap_angle_rad([np.pi + 0.1, -np.pi - 0.1, 0.2]), [-np.pi + 0.1, np.pi - 0.1, 0.2]
    )


def test_bad_sigma_is_rejected() -> None:
    with pytest.raises(ConfigError, match="heading sigma must be > 0"):
        heading_factor(KV, 0.0, 0.0, ROT)
