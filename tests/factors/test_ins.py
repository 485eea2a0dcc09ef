"""GNSS factors on an IMU pose: zero error at the true state, Jacobians against numerical derivatives, and
agreement with the Point3 factors they extend (same residual at the antenna position)."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from gtsam.utils.numerical_derivative import numericalDerivative11

from skyfactor.errors import ConfigError
from skyfactor.factors.doppler import DopplerBlock, drift_key, velocity_key
from skyfactor.factors.ins import (
    InsDopplerBlock,
    InsPseudorangeBlock,
    LocalFrame,
    bias_key,
    pose_heading_factor,
    pose_heading_residual,
    pose_key,
)
from skyfactor.factors.pseudorange import PseudorangeBlock, clock_key
from skyfactor.gnss.frames import llh_to_ecef
from skyfactor.gnss.measurement import pseudorange_residual, range_rate_residual

ORIGIN = llh_to_ecef([np.deg2rad(22.3), np.deg2rad(114.18), 10.0])
FRAME = LocalFrame.at(ORIGIN)
LEVER = np.array([0.3, -0.5, 0.9])
OMEGA = np.array([0.01, -0.02, 0.25])
P_SV = np.array([[-1.1e7, 2.2e7, 9.0e6], [-2.0e7, 1.0e7, 1.2e7], [-5.0e6, 1.5e7, 2.0e7]])
V_SV = np.array([[1800.0, 900.0, -2500.0], [-300.0, 2000.0, 1100.0], [2500.0, -700.0, 400.0]])
DT_SV = np.array([1e-4, -2e-4, 5e-5])
ATMOS = np.array([3.0, 5.0, 2.5])
KX, KV, KD, KG = pose_key(3), velocity_key(3), drift_key(3), clock_key("G", 3)
POSE = gtsam.Pose3(gtsam.Rot3.Ypr(0.7, 0.05, -0.03), np.array([120.0, -45.0, 2.0]))
V_ENU = np.array([6.0, -8.0, 0.2])
CLK, DRIFT = 250.0, 12.0


def antenna(pose: gtsam.Pose3) -> np.ndarray:
    return FRAME.to_ecef(pose.translation() + pose.rotation().matrix() @ LEVER)


def antenna_velocity(pose: gtsam.Pose3, v: np.ndarray) -> np.ndarray:
    return FRAME.rot_ecef_enu @ (v + pose.rotation().matrix() @ np.cross(OMEGA, LEVER))


def true_pr() -> np.ndarray:
    r, _ = pseudorange_residual(0.0, antenna(POSE), CLK, P_SV, DT_SV, ATMOS)
    return np.asarray(-r)


def true_rr() -> np.ndarray:
    r, _ = range_rate_residual(0.0, antenna(POSE), antenna_velocity(POSE, V_ENU), DRIFT, P_SV, V_SV, 0.0)
    return np.asarray(-r)


def values(pose: gtsam.Pose3, v: np.ndarray, clk: float = CLK, drift: float = DRIFT) -> gtsam.Values:
    out = gtsam.Values()
    out.insert(KX, pose)
    out.insert(KV, v)
    out.insert(KG, np.array([clk]))
    out.insert(KD, np.array([drift]))
    return out


def unit(n: int) -> list[gtsam.noiseModel.Base]:
    return [gtsam.noiseModel.Unit.Create(1)] * n


def pr_factors(offset_m: float = 0.0) -> list[gtsam.CustomFactor]:
    block = PseudorangeBlock(true_pr() + offset_m, P_SV, DT_SV, ATMOS)
    return InsPseudorangeBlock(block, FRAME, LEVER).factors(KX, [KG] * 3, unit(3))


def dop_factors(offset_mps: float = 0.0) -> list[gtsam.CustomFactor]:
    block = DopplerBlock(true_rr() + offset_mps, P_SV, V_SV, np.zeros(3))
    return InsDopplerBlock(block, FRAME, LEVER, OMEGA).factors(KX, KV, KD, unit(3))


def test_keys_are_distinct_symbols() -> None:
    assert gtsam.Symbol(pose_key(7)).chr() == ord("x") and gtsam.Symbol(pose_key(7)).index() == 7
    assert gtsam.Symbol(bias_key(2)).chr() == ord("b")
    assert len({pose_key(1), bias_key(1), velocity_key(1), drift_key(1), clock_key("G", 1)}) == 5


def test_local_frame_round_trip() -> None:
    p = np.array([[10.0, -20.0, 3.0], [1000.0, 500.0, -2.0]])
    np.testing.assert_allclose(FRAME.to_enu(FRAME.to_ecef(p)), p, atol=1e-8)
    np.testing.assert_allclose(FRAME.to_ecef(np.zeros(3)), ORIGIN)
    np.testing.assert_allclose(FRAME.rot_ecef_enu @ FRAME.rot_enu_ecef, np.eye(3), atol=1e-15)


def test_pseudorange_zero_error_at_true_state() -> None:
    for f in pr_factors():
        assert f.unwhitenedError(values(POSE, V_ENU))[0] == pytest.approx(0.0, abs=1e-6)
    # one metre more of clock is one metre less of residual
    assert pr_factors()[0].unwhitenedError(values(POSE, V_ENU, clk=CLK + 1.0))[0] == pytest.approx(
        -1.0, abs=1e-6
    )


def test_pseudorange_sees_the_lever_arm() -> None:
    """The antenna, not the IMU, is observed: the same pose without the lever arm leaves a residual."""
    block = PseudorangeBlock(true_pr(), P_SV, DT_SV, ATMOS)
    no_lever = InsPseudorangeBlock(block, FRAME, np.zeros(3)).factors(KX, [KG] * 3, unit(3))
    errs = [abs(f.unwhitenedError(values(POSE, V_ENU))[0]) for f in no_lever]
    assert max(errs) > 0.3


def test_pseudorange_jacobians_match_numerical_derivatives() -> None:
    pose = POSE.retract(np.array([0.02, -0.01, 0.03, 1.5, -2.0, 0.5]))
    vals = values(pose, V_ENU)
    for f in pr_factors(offset_m=4.0):
        a = f.linearize(vals).jacobian()[0]

        def err(p: gtsam.Pose3, f: gtsam.CustomFactor = f) -> np.ndarray:
            return np.asarray(f.unwhitenedError(values(p, V_ENU)))

        num = numericalDerivative11(err, pose, 1e-3)  # ECEF ~1e7 m: round-off 4e-9 m / delta
        np.testing.assert_allclose(a[:, :6], num, atol=1e-5)
        np.testing.assert_allclose(a[:, 6:], [[-1.0]])


def test_pseudorange_matches_point3_factor_at_the_antenna() -> None:
    """The linearised translation part equals the Point3 factor's A rotated into the pose frame."""
    block = PseudorangeBlock(true_pr() + 2.0, P_SV, DT_SV, ATMOS)
    pose_f = InsPseudorangeBlock(block, FRAME, LEVER).factors(KX, [KG] * 3, unit(3))[1]
    point_f = PseudorangeBlock(true_pr() + 2.0, P_SV, DT_SV, ATMOS).factors(KX, [KG] * 3, unit(3))[1]
    pv = gtsam.Values()
    pv.insert(KX, antenna(POSE))
    pv.insert(KG, np.array([CLK]))
    a_pose, b_pose = pose_f.linearize(values(POSE, V_ENU)).jacobian()
    a_pt, b_pt = point_f.linearize(pv).jacobian()
    np.testing.assert_allclose(b_pose, b_pt, atol=1e-9)
    rot = POSE.rotation().matrix()
    np.testing.assert_allclose(a_pose[:, 3:6], a_pt[:, :3] @ FRAME.rot_ecef_enu @ rot, atol=1e-12)


def test_doppler_zero_error_and_jacobians() -> None:
    for f in dop_factors():
        assert f.unwhitenedError(values(POSE, V_ENU))[0] == pytest.approx(0.0, abs=1e-7)
    pose = POSE.retract(np.array([-0.03, 0.02, 0.05, 3.0, 1.0, -0.5]))
    v1 = V_ENU + np.array([0.5, -0.3, 0.1])
    for f in dop_factors(offset_mps=0.7):
        a = f.linearize(values(pose, v1)).jacobian()[0]

        def err_p(p: gtsam.Pose3, f: gtsam.CustomFactor = f) -> np.ndarray:
            return np.asarray(f.unwhitenedError(values(p, v1)))

        def err_v(v: np.ndarray, f: gtsam.CustomFactor = f) -> np.ndarray:
            return np.asarray(f.unwhitenedError(values(pose, v)))

        np.testing.assert_allclose(a[:, :6], numericalDerivative11(err_p, pose, 1e-4), atol=1e-7)
        np.testing.assert_allclose(a[:, 6:9], numericalDerivative11(err_v, v1, 1e-3), atol=1e-9)
        np.testing.assert_allclose(a[:, 9:], [[-1.0]])


def test_doppler_rotation_moves_the_antenna_velocity() -> None:
    """With a body rate, the antenna moves relative to the IMU: dropping omega leaves a residual."""
    block = DopplerBlock(true_rr(), P_SV, V_SV, np.zeros(3))
    still = InsDopplerBlock(block, FRAME, LEVER, np.zeros(3)).factors(KX, KV, KD, unit(3))
    errs = [abs(f.unwhitenedError(values(POSE, V_ENU))[0]) for f in still]
    assert max(errs) > 0.05


@pytest.mark.parametrize("psi_deg", [0.0, 45.0, 179.0, 270.0])
def test_heading_zero_at_truth_and_jacobian(psi_deg: float) -> None:
    psi = np.deg2rad(psi_deg)
    # body y forward at heading psi: yaw about up = -psi
    pose = gtsam.Pose3(gtsam.Rot3.Ypr(-psi, 0.02, -0.01), np.zeros(3))
    r, _ = pose_heading_residual(pose.rotation().matrix(), psi)
    assert r == pytest.approx(0.0, abs=1e-3)  # roll/pitch move the forward axis's azimuth a little
    f = pose_heading_factor(KX, psi + 0.1, 0.05)
    vals = gtsam.Values()
    vals.insert(KX, pose)
    a = f.linearize(vals).jacobian()[0] * 0.05

    def err(p: gtsam.Pose3) -> np.ndarray:
        v = gtsam.Values()
        v.insert(KX, p)
        return np.asarray(f.unwhitenedError(v))

    np.testing.assert_allclose(a, numericalDerivative11(err, pose, 1e-5), atol=1e-7)
    assert f.unwhitenedError(vals)[0] == pytest.approx(-0.1, abs=1e-3)


def test_bad_inputs_are_config_errors() -> None:
    two = PseudorangeBlock(true_pr()[:2], P_SV[:2], DT_SV[:2], ATMOS[:2], group=[0, 1])
    with pytest.raises(ConfigError, match="observes one pose, got 2 groups"):
        InsPseudorangeBlock(two, FRAME, LEVER)
    with pytest.raises(ConfigError, match="3 rows got 1 clock keys"):
        InsPseudorangeBlock(PseudorangeBlock(true_pr(), P_SV, DT_SV, ATMOS), FRAME, LEVER).factors(
            KX, [KG], unit(3)
        )
    with pytest.raises(ConfigError, match="heading sigma must be > 0"):
        pose_heading_factor(KX, 0.0, 0.0)
