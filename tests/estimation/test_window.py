"""The sliding window on synthetic drives built from a known trajectory, and on the Hong Kong 2019 recording."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.estimation.graph import RobustKernel
from skyfactor.estimation.records import AtmosphereSettings
from skyfactor.estimation.solution import EpochStatus
from skyfactor.estimation.window import (
    HeadingInput,
    WindowCovariance,
    WindowSettings,
    run_window,
    solve_window,
)
from skyfactor.estimation.wls import WlsSettings
from skyfactor.gnss.constants import C_MPS
from skyfactor.gnss.frames import llh_to_ecef, rot_enu_ecef
from skyfactor.gnss.weighting import WeightingContext
from tests.synthetic_gnss import DRIVE_LLH, MakeDrive

R_ENU = rot_enu_ecef(DRIVE_LLH[0], DRIVE_LLH[1])


class UnitWeights:
    name = "unit"

    def variance_m2(self, ctx: WeightingContext) -> np.ndarray:
        return np.ones_like(ctx.el_rad)


WLS = WlsSettings(
    systems=("G", "C"), weighting=UnitWeights(), atmosphere=AtmosphereSettings(iono="off", tropo="off")
)
SETTINGS = WindowSettings(wls=WLS, kernel=RobustKernel.NONE, doppler_kernel=RobustKernel.NONE)


def test_noise_free_straight_drive_recovers_trajectory_and_velocity(straight_drive: MakeDrive) -> None:
    table, p_true, v_true = straight_drive()
    res = run_window(table, None, replace(SETTINGS, covariance=WindowCovariance.SMOOTHER))
    sol = res.solution
    assert np.all(sol.ok)
    assert np.max(np.linalg.norm(sol.p_ecef_m - p_true, axis=1)) < 1e-3
    # The first epoch starts at zero velocity and learns it from the Doppler; after that it is exact.
    assert np.max(np.linalg.norm(res.v_ecef_mps[1:] - v_true[1:], axis=1)) < 1e-3
    assert np.allclose(res.drift_mps[1:], 60.0, atol=1e-3)
    assert np.allclose(sol.clock_m[:, 0], 3000.0 + 60.0 * np.arange(40), atol=1e-3)
    cov = sol.cov_ecef_m2
    assert np.all(np.isfinite(cov)) and np.all(np.linalg.eigvalsh(cov) > 0.0)
    # The motion model accumulates information: the newest position is better known than epoch 0's.
    assert np.trace(cov[-1]) < np.trace(cov[0])


def test_clock_jump_and_empty_epoch_are_handled(straight_drive: MakeDrive) -> None:
    table, p_true, _ = straight_drive(clock_jump_at=20, empty_epoch=10)
    sol = solve_window(table, None, SETTINGS)
    assert sol.status[10] == EpochStatus.NO_MEASUREMENTS.value
    ok = np.arange(40) != 10
    assert np.all(sol.ok[ok])
    assert np.max(np.linalg.norm(sol.p_ecef_m[ok] - p_true[ok], axis=1)) < 1e-3
    assert sol.clock_m[25, 0] == pytest.approx(3000.0 + 60.0 * 25 + C_MPS * 1e-3, abs=1e-3)


def test_time_gap_restarts_from_wls(straight_drive: MakeDrive) -> None:
    table, p_true, _ = straight_drive(n=20)
    tow = table.tow_s.copy()
    tow[10:] += 100.0  # a 101 s gap: the window restarts
    table = replace(table, tow_s=tow)
    sol = solve_window(table, None, replace(SETTINGS, doppler=False))
    assert np.all(sol.ok)
    # Without Doppler, positions after the restart still come out right (pseudoranges are noise-free; the
    # motion model is wrong across the artificial gap, which is why it must not bridge it).
    assert np.max(np.linalg.norm(sol.p_ecef_m - p_true, axis=1)) < 1e-2


def test_stationary_segment_heading_does_not_pull(straight_drive: MakeDrive) -> None:
    table, _, v_true = straight_drive(n=30, stationary_until=15, dop_noise_mps=0.5)
    s = replace(SETTINGS, doppler_sigma_mps=0.5)
    plain = run_window(table, None, s)
    # A heading 90 degrees off the direction of travel while stationary, the true heading while moving.
    hd = np.where(np.arange(30) < 15, np.deg2rad(150.0), np.deg2rad(60.0))
    with_heading = run_window(table, None, s, heading=HeadingInput(hd, np.full(30, np.deg2rad(0.3))))
    assert not np.any(with_heading.heading_used[:15])
    assert np.all(with_heading.heading_used[17:])
    np.testing.assert_allclose(with_heading.v_ecef_mps[:15], plain.v_ecef_mps[:15], atol=1e-9)
    np.testing.assert_allclose(with_heading.solution.p_ecef_m[:15], plain.solution.p_ecef_m[:15], atol=1e-9)
    # While moving, the (right) heading takes the cross-track velocity error down.
    d = R_ENU.T @ np.array([np.sin(np.deg2rad(60.0)), np.cos(np.deg2rad(60.0)), 0.0])
    cross = R_ENU.T @ np.array([np.cos(np.deg2rad(60.0)), -np.sin(np.deg2rad(60.0)), 0.0])
    err_plain = np.abs((plain.v_ecef_mps[17:] - v_true[17:]) @ cross)
    err_head = np.abs((with_heading.v_ecef_mps[17:] - v_true[17:]) @ cross)
    assert np.mean(err_head) < 0.5 * np.mean(err_plain)
    assert np.all(np.abs(with_heading.v_ecef_mps[17:] @ d - 10.0) < 1.0)


def test_heading_of_wrong_length_is_rejected(straight_drive: MakeDrive) -> None:
    table, _, _ = straight_drive(n=5)
    with pytest.raises(ConfigError, match="one value per epoch"):
        solve_window(table, None, SETTINGS, heading=HeadingInput(np.zeros(4), np.ones(4)))


def test_settings_are_validated() -> None:
    with pytest.raises(ConfigError, match="lag_s must be > 0"):
        WindowSettings(lag_s=0.0)


def test_hong_kong_2019_horizontal_rms(real_data: Callable[..., Path]) -> None:
    from skyfactor.experiments.spp import load_rinex
    from skyfactor.gnss.frames import ecef_to_enu

    folder = real_data("hk_tst_20190428_ublox_kinematic")
    _, nav, table = load_rinex(
        folder / "COM3_190428_124409.obs", [folder / "hksc1180.19n", folder / "hksc1180.19b"], ("G", "C")
    )
    sol = solve_window(
        table,
        nav.iono_gps,
        WindowSettings(wls=replace(WindowSettings().wls, systems=("G", "C"))),
        iono_bds=nav.iono_bds,
    )
    truth = np.loadtxt(folder / "groundTruth_TST.csv", delimiter=",")
    tow_truth = {int(r[1]): r for r in truth}
    err = []
    for i in np.flatnonzero(sol.ok):
        r = tow_truth.get(int(np.round(sol.tow_s[i])))
        if r is None:
            continue
        o = llh_to_ecef([np.deg2rad(r[2]), np.deg2rad(r[3]), r[4]])
        err.append(np.linalg.norm(ecef_to_enu(sol.p_ecef_m[i][None, :], o)[0, :2]))
    assert len(err) == 485
    assert np.sqrt(np.mean(np.square(err))) <= 12.0


def test_batch_smoother_agrees_with_incremental(straight_drive: MakeDrive) -> None:
    from skyfactor.estimation.window import SmootherKind

    table, p_true, _ = straight_drive(n=15)
    inc = solve_window(table, None, SETTINGS)
    bat = solve_window(table, None, replace(SETTINGS, smoother=SmootherKind.BATCH))
    assert np.all(bat.ok)
    assert np.max(np.linalg.norm(bat.p_ecef_m - p_true, axis=1)) < 1e-3
    np.testing.assert_allclose(bat.cov_ecef_m2, inc.cov_ecef_m2, rtol=1e-6, atol=1e-9)
