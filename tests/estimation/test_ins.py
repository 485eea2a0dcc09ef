"""GNSS/INS window: noise-free straight and turning drives recover the truth; outages, gaps, bad inputs."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.estimation.graph import RobustKernel
from skyfactor.estimation.ins import (
    ImuData,
    InsSettings,
    imu_intervals,
    level_attitude,
    normal_gravity_mps2,
    run_ins,
)
from skyfactor.estimation.records import AtmosphereSettings
from skyfactor.estimation.solution import EpochStatus, Estimator
from skyfactor.estimation.window import HeadingInput
from skyfactor.estimation.wls import WlsSettings
from skyfactor.gnss.frames import ecef_to_enu
from skyfactor.gnss.weighting import WeightingContext
from tests.synthetic_gnss import ImuDrive, MakeImuDrive, records_subset

LEVER = (0.3, 0.6, 1.4)


class UnitWeights:
    name = "unit"

    def variance_m2(self, ctx: WeightingContext) -> np.ndarray:
        return np.ones_like(ctx.el_rad)


SETTINGS = InsSettings(
    wls=WlsSettings(
        systems=("G", "C"), weighting=UnitWeights(), atmosphere=AtmosphereSettings(iono="off", tropo="off")
    ),
    kernel=RobustKernel.NONE,
    doppler_kernel=RobustKernel.NONE,
    lever_arm_m=LEVER,
    gravity_mps2=9.79,
)


def imu_of(d: ImuDrive) -> ImuData:
    return ImuData(d.imu_t_s, d.gyro_radps, d.accel_mps2)


def heading_of(d: ImuDrive, sigma_deg: float = 2.0) -> HeadingInput:
    n = d.table.n_epochs
    return HeadingInput(d.heading_rad.copy(), np.full(n, math.radians(sigma_deg)))


def errors_m(d: ImuDrive, p: np.ndarray) -> np.ndarray:
    return np.linalg.norm(p - d.p_ant_ecef_m, axis=1)


@pytest.mark.parametrize("kind", ["straight", "turn"])
def test_noise_free_drive_recovers_the_truth_to_centimetres(imu_drive: MakeImuDrive, kind: str) -> None:
    d = imu_drive(kind, n=30)
    res = run_ins(d.table, None, imu_of(d), SETTINGS, heading=heading_of(d))
    sol = res.solution
    assert sol.estimator is Estimator.INS
    assert np.all(sol.status == EpochStatus.OK.value), sol.reason
    err = errors_m(d, sol.p_ecef_m)
    assert np.max(err[5:]) < 0.02, err
    np.testing.assert_allclose(res.v_ecef_mps[5:], d.v_ant_ecef_mps[5:], atol=0.02)
    dh = np.angle(np.exp(1j * (res.heading_rad[5:] - d.heading_rad[5:])))
    assert np.max(np.abs(dh)) < math.radians(0.2)
    assert np.all(np.abs(res.accel_bias_mps2[-1]) < 0.02) and np.all(np.abs(res.gyro_bias_radps[-1]) < 1e-3)
    # the covariance is a covariance of the antenna position in ECEF
    assert np.all(np.linalg.eigvalsh(sol.cov_ecef_m2[-1]) > 0.0)


def test_heading_from_doppler_without_ahrs(imu_drive: MakeImuDrive) -> None:
    d = imu_drive("turn", n=30)
    res = run_ins(d.table, None, imu_of(d), SETTINGS)
    assert np.all(res.solution.ok)
    assert np.max(errors_m(d, res.solution.p_ecef_m)[10:]) < 0.05


def test_outage_is_carried_by_the_imu_with_a_growing_covariance(imu_drive: MakeImuDrive) -> None:
    d = imu_drive("turn", n=40)
    tab = d.table
    keep = (tab.epoch_index < 15) | (tab.epoch_index >= 30)
    table = records_subset(tab, keep)
    res = run_ins(table, None, imu_of(d), SETTINGS, heading=heading_of(d))
    sol = res.solution
    assert np.all(sol.ok)  # 100 % availability through the outage
    assert res.imu_only[15:30].all() and not res.imu_only[:15].any() and not res.imu_only[30:].any()
    sig_h = np.sqrt(sol.cov_ecef_m2[:, 0, 0] + sol.cov_ecef_m2[:, 1, 1] + sol.cov_ecef_m2[:, 2, 2])
    assert np.all(np.diff(sig_h[15:30]) > 0.0)  # grows while the IMU carries alone
    assert sig_h[29] > 3.0 * sig_h[14] and sig_h[31] < sig_h[29]
    assert np.max(errors_m(d, sol.p_ecef_m)[15:30]) < 0.1  # a perfect IMU does not drift


def test_imu_gap_is_bridged_and_reported(imu_drive: MakeImuDrive) -> None:
    d = imu_drive("straight", n=20)
    t = d.imu_t_s
    keep = ~((t > t[0] + 8.2) & (t < t[0] + 8.7))  # half a second without IMU
    imu = ImuData(t[keep], d.gyro_radps[keep], d.accel_mps2[keep])
    res = run_ins(d.table, None, imu, SETTINGS, heading=heading_of(d))
    assert np.all(res.solution.ok)
    assert any("IMU gap of 0.5" in n and "bridged" in n for n in res.notes), res.notes
    assert np.max(errors_m(d, res.solution.p_ecef_m)[5:]) < 0.1
    long_gap = ~((t > t[0] + 8.2) & (t < t[0] + 11.5))
    imu2 = ImuData(t[long_gap], d.gyro_radps[long_gap], d.accel_mps2[long_gap])
    res2 = run_ins(d.table, None, imu2, SETTINGS, heading=heading_of(d))
    assert any("window restarted" in n for n in res2.notes), res2.notes
    assert res2.solution.status[9] == EpochStatus.OK.value or "ins not started" in res2.solution.reason[9]


def test_static_start_without_heading_waits_and_names_why(imu_drive: MakeImuDrive) -> None:
    d = imu_drive("straight", n=15, speed_mps=0.0, accel_mps2=0.5)  # at rest, then speeding up
    res = run_ins(d.table, None, imu_of(d), SETTINGS)
    sol = res.solution
    assert not sol.ok[0] and "not aligned" in sol.reason[0]
    first = int(np.flatnonzero(sol.ok)[0])
    assert first <= 6  # 0.5 m/s^2: 2 m/s after 4 s
    assert np.all(sol.ok[first:])


def test_levelling_and_intervals() -> None:
    rot = level_attitude(np.array([0.0, 0.0, 9.8]), math.radians(90.0))
    np.testing.assert_allclose(rot[:, 1], [1.0, 0.0, 0.0], atol=1e-12)  # forward points east
    tilted = level_attitude(np.array([0.1, 0.2, 9.8]), 0.3)
    np.testing.assert_allclose(tilted @ np.array([0.1, 0.2, 9.8]) / np.linalg.norm([0.1, 0.2, 9.8]), [0, 0, 1],
                               atol=1e-12)  # fmt: skip
    imu = ImuData(np.array([0.0, 0.01, 0.02, 0.5]), np.zeros((4, 3)), np.tile([0.0, 0.0, 9.8], (4, 1)))
    acc, _, dt, gap = imu_intervals(imu, 0.005, 0.6)
    np.testing.assert_allclose(acc, np.tile([0.0, 0.0, 9.8], (dt.size, 1)))
    assert dt.sum() == pytest.approx(0.595) and gap == pytest.approx(0.48)
    assert normal_gravity_mps2(math.radians(22.3), 5.0) == pytest.approx(9.7877, abs=2e-4)
    assert normal_gravity_mps2(math.radians(90.0)) == pytest.approx(9.8321849, abs=1e-6)


def test_bad_imu_data_and_settings_are_named() -> None:
    with pytest.raises(ConfigError, match=r"IMU sample 1 \(t = 2.0 s\) is not finite"):
        ImuData(np.array([1.0, 2.0]), np.array([[0, 0, 0], [np.nan, 0, 0]], float), np.zeros((2, 3)))
    with pytest.raises(ConfigError, match=r"IMU sample 2 \(t = 1.5 s\) is not after"):
        ImuData(np.array([1.0, 2.0, 1.5]), np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ConfigError, match="gravity_mps2 must be in"):
        InsSettings(gravity_mps2=1.0)
    with pytest.raises(ConfigError, match="lag_s must be > 0"):
        InsSettings(lag_s=0.0)


def test_imu_time_offset_is_applied(imu_drive: MakeImuDrive) -> None:
    """IMU stamps 0.3 s late and the offset that undoes it give the result of the on-time stamps."""
    d = imu_drive("straight", n=12)
    on_time = run_ins(d.table, None, imu_of(d), SETTINGS, heading=heading_of(d)).solution
    late = ImuData(d.imu_t_s + 0.3, d.gyro_radps, d.accel_mps2)
    undone = run_ins(d.table, None, late, replace(SETTINGS, imu_time_offset_s=-0.3), heading=heading_of(d))
    np.testing.assert_allclose(undone.solution.p_ecef_m, on_time.p_ecef_m, atol=1e-6)
    late_res = run_ins(d.table, None, late, SETTINGS, heading=heading_of(d))
    assert late_res.solution.ok[0] and any("IMU gap of 0.300 s" in n for n in late_res.notes), late_res.notes


def test_enu_helper_consistency(imu_drive: MakeImuDrive) -> None:
    d = imu_drive("straight", n=5)
    enu = ecef_to_enu(d.p_ant_ecef_m, d.p_ant_ecef_m[0])
    assert np.linalg.norm(enu[-1, :2]) > 30.0  # 4 s at >= 10 m/s
