"""Shared test fixtures: the real data (and a skip when it is absent) and the builders of synthetic
measurement tables (:mod:`tests.synthetic_gnss`). Nothing imports this module: tests take fixtures."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from tests import real_data as _real
from tests import synthetic_gnss as _syn


@pytest.fixture
def shared_real() -> Path:
    """The real-data folder (it may be absent: tests check and skip)."""
    return _real.SHARED_REAL


@pytest.fixture
def real_data() -> Callable[..., Path]:
    """``real_data(*parts)``: the path of a file in the real-data folder; skips the test when it is absent."""
    return _real.real_data


@pytest.fixture
def repo_root() -> Path:
    """The repository checkout."""
    return _real.REPO


@pytest.fixture
def synthetic_table() -> _syn.MakeSynthetic:
    """``synthetic_table(n_epochs=5, seed=0, noise_m=1.0, bias_m=None, sky=None, speed_mps=10.0)``: a receiver
    driving east under ~10 G, C, E satellites with atmosphere and noise, and its truth
    (:func:`tests.synthetic_gnss.moving_receiver`)."""
    return _syn.moving_receiver


@pytest.fixture
def sky_table() -> _syn.MakeSkyTable:
    """``sky_table(epochs, clock_m=(150, -40), noise=None)``: exact pseudoranges of (el_deg, az_deg, system)
    satellites per epoch seen from ``P_RX`` (:func:`tests.synthetic_gnss.sky_geometry`)."""
    return _syn.sky_geometry


@pytest.fixture
def straight_drive() -> _syn.MakeDrive:
    """``straight_drive(n=40, ...)``: a drive with exact pseudoranges and Doppler; (table, p_true, v_true)
    (:func:`tests.synthetic_gnss.straight_drive`)."""
    return _syn.straight_drive


@pytest.fixture
def imu_drive() -> _syn.MakeImuDrive:
    """``imu_drive(kind="straight" | "turn", n=40, ...)``: a level drive with exact GNSS at the antenna and the
    exact IMU of the body (:func:`tests.synthetic_gnss.imu_drive`)."""
    return _syn.imu_drive
