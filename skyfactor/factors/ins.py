"""GNSS factors on an IMU pose: pseudorange, range rate (Doppler) and AHRS heading at the *antenna*.

The GNSS/INS state of an epoch (:mod:`skyfactor.estimation.ins`) is a ``gtsam.Pose3`` ``T_enu_imu`` (the IMU
frame, axes those of the body: x right, y forward, z up; origin at the IMU) in a local ENU frame anchored at a
reference point (:class:`LocalFrame`), a velocity ``v_enu`` (``Vector3``, m/s, of the IMU) and an IMU bias.
The GNSS antenna sits at the lever arm ``l`` (IMU frame, m) of the pose::

    p_ant_ecef = o_ecef + R_ecef_enu (t + R l)
    v_ant_ecef = R_ecef_enu (v + R (omega x l))

with ``(R, t)`` the pose, ``o_ecef`` the frame origin and ``omega`` the body angular rate [rad/s], frozen per
factor (from the gyro). Every factor here evaluates the one measurement equation of skyfactor through
:class:`~skyfactor.factors.pseudorange.PseudorangeBlock` and :class:`~skyfactor.factors.doppler.DopplerBlock`
(their vectorised, cached evaluation) and chains their ECEF Jacobians with the pose's: for a right
perturbation ``T' = T Exp([dtheta, dt])`` (GTSAM's ``Pose3`` retract, rotation first)::

    d p_ant_ecef / d[dtheta, dt] = R_ecef_enu [-R [l]x , R]
    d v_ant_ecef / d dtheta      = -R_ecef_enu R [omega x l]x,     d v_ant_ecef / d v = R_ecef_enu

Keys: pose :func:`pose_key` (symbol ``x``), velocity :func:`~skyfactor.factors.doppler.velocity_key`
(``v``, a ``Vector3`` here, ENU), bias :func:`bias_key` (``b``), clocks and drift as for the other factors
(1-vectors, m and m/s).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..gnss.frames import ecef_to_llh, rot_enu_ecef
from .doppler import DopplerBlock
from .heading import wrap_angle_rad
from .pseudorange import PseudorangeBlock

if TYPE_CHECKING:
    import gtsam

__all__ = [
    "InsDopplerBlock",
    "InsPseudorangeBlock",
    "LocalFrame",
    "antenna_jacobian",
    "bias_key",
    "pose_heading_factor",
    "pose_heading_residual",
    "pose_key",
    "skew",
]

FloatArray = npt.NDArray[np.float64]

_MINUS_ONE = np.array([[-1.0]])
_FORWARD = np.array([0.0, 1.0, 0.0])
"""The body's forward axis (skyfactor body: x right, y forward, z up)."""


def pose_key(index: int = 0) -> int:
    """GTSAM key of the IMU pose ``T_enu_imu`` (``Pose3``) of state ``index``: symbol ``x``."""
    import gtsam

    return int(gtsam.symbol("x", index))


def bias_key(index: int = 0) -> int:
    """GTSAM key of the IMU bias (``imuBias.ConstantBias``: accelerometer, gyro) of state ``index``: ``b``."""
    import gtsam

    return int(gtsam.symbol("b", index))


def skew(w: npt.ArrayLike) -> FloatArray:
    """(3, 3) cross-product matrix ``[w]x`` (``[w]x a = w x a``)."""
    x, y, z = np.asarray(w, dtype=np.float64).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@dataclass(frozen=True)
class LocalFrame:
    """A local ENU frame anchored at ``origin_ecef_m`` (axes east, north, up of the origin's ellipsoid normal).

    A tangent plane, not a curvilinear frame: it is exact as a Cartesian frame (the factors map it to ECEF),
    but its "up" leans from the local vertical by ``d / R_earth`` at a distance ``d`` (0.16 mrad per km), which
    the gravity model of :mod:`skyfactor.estimation.ins` neglects.
    """

    origin_ecef_m: FloatArray
    """(3,) origin, ECEF [m]."""
    rot_enu_ecef: FloatArray
    """(3, 3) rotation taking ECEF vectors to ENU."""

    @classmethod
    def at(cls, origin_ecef_m: npt.ArrayLike) -> LocalFrame:
        """The frame anchored at ``origin_ecef_m`` (3,) [m]."""
        o = np.asarray(origin_ecef_m, dtype=np.float64).reshape(3).copy()
        llh = ecef_to_llh(o)
        return cls(o, rot_enu_ecef(float(llh[0]), float(llh[1])))

    @property
    def rot_ecef_enu(self) -> FloatArray:
        """(3, 3) rotation taking ENU vectors to ECEF."""
        return np.ascontiguousarray(self.rot_enu_ecef.T)

    def to_ecef(self, p_enu_m: npt.ArrayLike) -> FloatArray:
        """Points (..., 3) ENU [m] to ECEF [m]."""
        return np.asarray(self.origin_ecef_m + np.asarray(p_enu_m, dtype=np.float64) @ self.rot_enu_ecef)

    def to_enu(self, p_ecef_m: npt.ArrayLike) -> FloatArray:
        """Points (..., 3) ECEF [m] to ENU [m]."""
        return np.asarray((np.asarray(p_ecef_m, dtype=np.float64) - self.origin_ecef_m) @ self.rot_enu_ecef.T)


def antenna_jacobian(
    rot_enu_imu: FloatArray, lever_arm_m: FloatArray, rot_ecef_enu: FloatArray
) -> FloatArray:
    """(3, 6) ``d p_ant_ecef / d[dtheta, dt]`` of the antenna at ``lever_arm_m`` for a right pose perturbation."""
    out = np.empty((3, 6))
    out[:, :3] = -rot_ecef_enu @ rot_enu_imu @ skew(lever_arm_m)
    out[:, 3:] = rot_ecef_enu @ rot_enu_imu
    return out


class InsPseudorangeBlock:
    """N pseudorange factors of one epoch on the antenna of one pose.

    ``r_i = pr_i - (|p_sv,i - p_ant| + omega_e (x_sv,i y_ant - y_sv,i x_ant) / c + b - c dt_sv,i + delay_i)``,
    ``p_ant = o + R_ecef_enu (t + R l)``

    ``block`` the frozen measurement inputs (one group), ``frame`` the local frame of the poses, ``lever_arm_m``
    (3,) the antenna in the IMU frame [m]. A factor's error is the unwhitened residual; its Jacobians are
    ``dr/dpose = J_ecef A`` (1x6, :func:`antenna_jacobian`) and ``dr/db = -1``. The evaluation is cached per pose
    (one call of the measurement equation for all N rows).
    """

    __slots__ = ("_jpose", "_key", "_r0", "block", "frame", "lever_arm_m")

    def __init__(self, block: PseudorangeBlock, frame: LocalFrame, lever_arm_m: npt.ArrayLike) -> None:
        if block.n_groups != 1:
            raise ConfigError(f"an INS pseudorange block observes one pose, got {block.n_groups} groups")
        self.block = block
        self.frame = frame
        self.lever_arm_m = np.asarray(lever_arm_m, dtype=np.float64).reshape(3).copy()
        self._key = b""
        self._r0 = np.zeros(len(block))
        self._jpose = np.zeros((len(block), 1, 6))

    def __len__(self) -> int:
        return len(self.block)

    def antenna_ecef_m(self, pose_matrix: FloatArray) -> FloatArray:
        """(3,) antenna position, ECEF [m], of the pose given as its (4, 4) matrix."""
        rot, t = pose_matrix[:3, :3], pose_matrix[:3, 3]
        return self.frame.to_ecef(t + rot @ self.lever_arm_m)

    def at(self, pose_matrix: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(r (N,), J_pose (N, 1, 6))`` at the pose (4, 4) with zero clocks."""
        key = pose_matrix.tobytes()
        if key != self._key:
            r0, j = self.block.at(self.antenna_ecef_m(pose_matrix))
            a = antenna_jacobian(pose_matrix[:3, :3], self.lever_arm_m, self.frame.rot_ecef_enu)
            self._r0 = r0
            self._jpose = j @ a
            self._key = key
        return self._r0, self._jpose

    def residual_m(self, pose_matrix: FloatArray, b_rx_m: npt.ArrayLike) -> FloatArray:
        """(N,) residuals at the pose (4, 4) and per-row receiver clocks [m] (direct evaluation)."""
        return self.block.residual_m(self.antenna_ecef_m(pose_matrix), b_rx_m)

    def factors(
        self, key_pose: int, keys_clk: Sequence[int], noise_models: Sequence[gtsam.noiseModel.Base]
    ) -> list[gtsam.CustomFactor]:
        """One ``CustomFactor`` per row on ``(key_pose, keys_clk[i])`` with ``noise_models[i]``."""
        import gtsam

        n = len(self)
        if len(keys_clk) != n or len(noise_models) != n:
            raise ConfigError(
                f"INS pseudorange block of {n} rows got {len(keys_clk)} clock keys and {len(noise_models)} "
                "noise models; pass one of each per row"
            )
        out = []
        for i in range(n):
            kc = int(keys_clk[i])
            out.append(
                gtsam.CustomFactor(noise_models[i], [int(key_pose), kc], _pr_error(self, i, key_pose, kc))
            )
        return out


def _pr_error(block: InsPseudorangeBlock, i: int, key_pose: int, key_clk: int) -> Any:
    minus_one = _MINUS_ONE

    def error(_this: object, v: gtsam.Values, h: list[FloatArray] | None) -> FloatArray:
        r0, jp = block.at(v.atPose3(key_pose).matrix())
        if h is not None:
            h[0] = jp[i]
            h[1] = minus_one
        return r0[i : i + 1] - v.atVector(key_clk)

    return error


class InsDopplerBlock:
    """N range-rate factors of one epoch on the antenna of one pose and velocity.

    ``r_i = rr_i - (u . (v_sv - v_ant) + omega_e/c (...) + d - c ddt_sv)`` (the range-rate equation of
    :mod:`skyfactor.factors.doppler`) with ``v_ant = R_ecef_enu (v + R (omega x l))``.

    ``omega_body_radps`` (3,) the body rate at the epoch [rad/s], held fixed (from the gyro, bias-corrected).
    Jacobians: ``dr/dpose = J_p A + J_v [-R_ecef_enu R [omega x l]x, 0]`` (1x6), ``dr/dv = J_v R_ecef_enu``
    (1x3), ``dr/dd = -1``.
    """

    __slots__ = ("_jpose", "_jvel", "_key", "_r0", "block", "frame", "lever_arm_m", "omega_body_radps")

    def __init__(
        self,
        block: DopplerBlock,
        frame: LocalFrame,
        lever_arm_m: npt.ArrayLike,
        omega_body_radps: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> None:
        self.block = block
        self.frame = frame
        self.lever_arm_m = np.asarray(lever_arm_m, dtype=np.float64).reshape(3).copy()
        self.omega_body_radps = np.asarray(omega_body_radps, dtype=np.float64).reshape(3).copy()
        self._key = b""
        n = len(block)
        self._r0 = np.zeros(n)
        self._jpose = np.zeros((n, 1, 6))
        self._jvel = np.zeros((n, 1, 3))

    def __len__(self) -> int:
        return len(self.block)

    def antenna_ecef(self, pose_matrix: FloatArray, v_enu_mps: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Antenna position [m] and velocity [m/s], ECEF, of the pose (4, 4) and IMU velocity (ENU)."""
        rot, t = pose_matrix[:3, :3], pose_matrix[:3, 3]
        p = self.frame.to_ecef(t + rot @ self.lever_arm_m)
        v = self.frame.rot_ecef_enu @ (v_enu_mps + rot @ np.cross(self.omega_body_radps, self.lever_arm_m))
        return p, v

    def at(self, pose_matrix: FloatArray, v_enu_mps: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(r (N,), J_pose (N, 1, 6), J_vel (N, 1, 3))`` at the pose and velocity with a zero clock drift."""
        key = pose_matrix.tobytes() + v_enu_mps.tobytes()
        if key != self._key:
            p, v = self.antenna_ecef(pose_matrix, v_enu_mps)
            r0, jp, jv = self.block.at(p, v)
            rot = pose_matrix[:3, :3]
            r_ee = self.frame.rot_ecef_enu
            a = antenna_jacobian(rot, self.lever_arm_m, r_ee)
            b = np.zeros((3, 6))
            b[:, :3] = -r_ee @ rot @ skew(np.cross(self.omega_body_radps, self.lever_arm_m))
            self._r0 = r0
            self._jpose = jp @ a + jv @ b
            self._jvel = jv @ r_ee
            self._key = key
        return self._r0, self._jpose, self._jvel

    def residual_mps(self, pose_matrix: FloatArray, v_enu_mps: FloatArray, d_rx_mps: float) -> FloatArray:
        """(N,) residuals at the pose, velocity and clock drift (direct evaluation)."""
        p, v = self.antenna_ecef(pose_matrix, v_enu_mps)
        return self.block.residual_mps(p, v, d_rx_mps)

    def factors(
        self, key_pose: int, key_vel: int, key_drift: int, noise_models: Sequence[gtsam.noiseModel.Base]
    ) -> list[gtsam.CustomFactor]:
        """One ``CustomFactor`` per row on ``(key_pose, key_vel, key_drift)`` with ``noise_models[i]``."""
        import gtsam

        n = len(self)
        if len(noise_models) != n:
            raise ConfigError(f"INS Doppler block of {n} rows got {len(noise_models)} noise models")
        keys = [int(key_pose), int(key_vel), int(key_drift)]
        return [gtsam.CustomFactor(noise_models[i], keys, _dop_error(self, i, keys)) for i in range(n)]


def _dop_error(block: InsDopplerBlock, i: int, keys: list[int]) -> Any:
    kp, kv, kd = keys
    minus_one = _MINUS_ONE

    def error(_this: object, v: gtsam.Values, h: list[FloatArray] | None) -> FloatArray:
        r0, jp, jv = block.at(v.atPose3(kp).matrix(), np.asarray(v.atVector(kv), dtype=np.float64))
        if h is not None:
            h[0] = jp[i]
            h[1] = jv[i]
            h[2] = minus_one
        return np.array([r0[i] - v.atVector(kd)[0]])

    return error


def pose_heading_residual(rot_enu_imu: FloatArray, heading_rad: float) -> tuple[float, FloatArray]:
    """``(r, J (1, 6))``: ``r = wrap(atan2(f_e, f_n) - psi)`` with ``f = R e_y`` the body's forward axis in ENU.

    ``J = [(f_n, -f_e, 0) / (f_e^2 + f_n^2) (-R [e_y]x), 0]`` for a right perturbation; a forward axis
    within 1e-6 of vertical gives ``r = 0`` and ``J = 0`` (no heading defined).
    """
    f = rot_enu_imu @ _FORWARD
    s2 = float(f[0] * f[0] + f[1] * f[1])
    if s2 < 1e-12:
        return 0.0, np.zeros((1, 6))
    r = float(wrap_angle_rad(np.arctan2(f[0], f[1]) - heading_rad))
    j = np.zeros((1, 6))
    j[0, :3] = (np.array([f[1], -f[0], 0.0]) / s2) @ (-rot_enu_imu @ skew(_FORWARD))
    return r, j


def pose_heading_factor(key_pose: int, heading_rad: float, sigma_rad: float) -> gtsam.CustomFactor:
    """AHRS heading on the pose's forward axis (:func:`pose_heading_residual`).

    ``heading_rad`` clockwise from north [rad]; ``sigma_rad`` its standard deviation [rad] (> 0).
    """
    import gtsam

    if not sigma_rad > 0.0:
        raise ConfigError(f"heading sigma must be > 0 rad, got {sigma_rad}")
    psi = float(heading_rad)

    def error(_this: object, v: gtsam.Values, h: list[FloatArray] | None) -> FloatArray:
        r, j = pose_heading_residual(v.atPose3(key_pose).rotation().matrix(), psi)
        if h is not None:
            h[0] = j
        return np.array([r])

    return gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(1, float(sigma_rad)), [int(key_pose)], error)
