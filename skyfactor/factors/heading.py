"""AHRS heading as a constraint on the direction of the horizontal velocity.

``r = wrap(atan2(v_e, v_n) - psi)``, ``(v_e, v_n) = R_en v_rx``

``psi`` the AHRS heading [rad], clockwise from north (a car moves along its heading, no side slip);
``R_en`` (2, 3) the east and north rows of the ECEF-to-ENU rotation at the reference position; key: the
receiver velocity (``Point3``, ECEF m/s). Jacobian ``dr/dv = (v_n, -v_e) / (v_e^2 + v_n^2) R_en``.

Off when stationary: the direction of a zero velocity is undefined and its noise is unbounded, so where the
horizontal speed at the linearisation point is below ``min_speed_mps`` the factor returns a zero error with
zero Jacobian (it neither pulls nor adds information). The estimator should also leave the factor out of
epochs it believes stationary (see :func:`heading_factor`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

if TYPE_CHECKING:
    import gtsam

__all__ = ["heading_factor", "heading_residual", "wrap_angle_rad"]

FloatArray = npt.NDArray[np.float64]


def wrap_angle_rad(a: npt.ArrayLike) -> FloatArray:
    """Angles wrapped to [-pi, pi)."""
    return np.asarray(np.mod(np.asarray(a, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi)


def heading_residual(
    v_rx_ecef_mps: FloatArray, heading_rad: float, rot_en_ecef: FloatArray, min_speed_mps: float
) -> tuple[float, FloatArray]:
    """``(r, J (1, 3))`` of the heading factor at velocity ``v`` (zero and zero when below ``min_speed_mps``)."""
    en = rot_en_ecef @ v_rx_ecef_mps
    s2 = float(en[0] * en[0] + en[1] * en[1])
    if s2 < min_speed_mps * min_speed_mps:
        return 0.0, np.zeros((1, 3))
    r = float(wrap_angle_rad(np.arctan2(en[0], en[1]) - heading_rad))
    jac = (np.array([en[1], -en[0]]) / s2) @ rot_en_ecef
    return r, jac.reshape(1, 3)


def heading_factor(
    key_vel: int,
    heading_rad: float,
    sigma_rad: float,
    rot_enu_ecef: FloatArray,
    min_speed_mps: float = 1.0,
) -> gtsam.CustomFactor:
    """Heading factor on the receiver velocity (see the module docstring for the residual).

    ``heading_rad`` AHRS heading, clockwise from north [rad]; ``sigma_rad`` its standard deviation (from the
    AHRS quality, plus whatever slip the vehicle may have); ``rot_enu_ecef`` (3, 3) ECEF-to-ENU rotation at the
    reference position; ``min_speed_mps`` horizontal speed below which the factor is off [m/s].
    """
    import gtsam

    if not sigma_rad > 0.0:
        raise ConfigError(f"heading sigma must be > 0 rad, got {sigma_rad}")
    if not min_speed_mps > 0.0:
        raise ConfigError(f"heading min_speed_mps must be > 0 m/s, got {min_speed_mps}")
    rot_en = np.ascontiguousarray(np.asarray(rot_enu_ecef, dtype=np.float64)[:2])
    psi = float(heading_rad)
    v_min = float(min_speed_mps)

    def error(_this: object, v: gtsam.Values, h: list[FloatArray] | None) -> FloatArray:
        r, jac = heading_residual(v.atPoint3(key_vel), psi, rot_en, v_min)
        if h is not None:
            h[0] = jac
        return np.array([r])

    return gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(1, float(sigma_rad)), [key_vel], error)
