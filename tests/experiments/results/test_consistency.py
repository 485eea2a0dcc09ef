"""Covariance consistency metrics: the 95 % ellipse coverage and the mean NEES, on seeded Gaussian errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from skyfactor.experiments.results.metrics import (
    CHI2_2DOF_95,
    consistency_metrics,
    enu_covariances,
)
from skyfactor.experiments.results.tables import comparison_tables, positioning_table
from skyfactor.gnss.frames import llh_to_ecef, rot_enu_ecef

LAT, LON = math.radians(22.3), math.radians(114.17)


def _errors(n: int, cov_enu: np.ndarray, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.multivariate_normal(np.zeros(3), cov_enu, size=n)


def test_chi2_quantile_is_the_textbook_value() -> None:
    assert CHI2_2DOF_95 == pytest.approx(5.991, abs=5e-4)


def test_honest_covariance_covers_95_percent_and_nees_is_two() -> None:
    cov = np.array([[9.0, 4.0, 0.0], [4.0, 4.0, 1.0], [0.0, 1.0, 25.0]])  # correlated E/N
    err = _errors(20000, cov, seed=5)
    n = err.shape[0]
    m = consistency_metrics(err, np.tile(cov, (n, 1, 1)), np.ones(n, bool), np.ones(n, bool))
    assert m["coverage_95_2d"] == pytest.approx(0.95, abs=0.006)
    assert m["mean_nees_2d"] == pytest.approx(2.0, abs=0.06)
    # The full 2x2 block counts: the correlation with the wrong sign gives trace(P^-1 C) = 5.2.
    flipped = cov * np.array([[1.0, -1.0, 1.0], [-1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    m_flip = consistency_metrics(err, np.tile(flipped, (n, 1, 1)), np.ones(n, bool), np.ones(n, bool))
    assert m_flip["mean_nees_2d"] == pytest.approx(5.2, rel=0.05)


def test_too_small_covariance_is_caught() -> None:
    cov = np.diag([4.0, 4.0, 9.0])
    err = _errors(5000, cov, seed=6)
    n = err.shape[0]
    m = consistency_metrics(err, np.tile(cov / 25.0, (n, 1, 1)), np.ones(n, bool), np.ones(n, bool))
    # 5x too small in sigma: inside the ellipse only where |e|^2 / 4 <= 5.991 / 25, P = 1 - exp(-0.12)
    assert m["coverage_95_2d"] == pytest.approx(1.0 - math.exp(-CHI2_2DOF_95 / 50.0), abs=0.02)
    assert m["mean_nees_2d"] == pytest.approx(50.0, rel=0.05)


def test_unsolved_no_truth_and_unusable_covariances() -> None:
    err = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.5, 0.0], [np.nan] * 3, [9.0, 9.0, 0.0]])
    cov = np.tile(np.eye(3), (5, 1, 1))
    cov[1] = np.nan  # no covariance reported: counted outside, left out of the NEES
    cov[2, :2, :2] = [[1.0, 2.0], [2.0, 1.0]]  # not positive definite: the same
    solved = np.array([True, True, True, False, True])
    truth = np.array([True, True, True, True, False])
    m = consistency_metrics(err, cov, truth, solved)
    assert m["coverage_95_2d"] == pytest.approx(1.0 / 3.0)
    assert m["mean_nees_2d"] == pytest.approx(1.0)
    none = consistency_metrics(err, cov, np.zeros(5, bool), solved)
    assert none == {"coverage_95_2d": None, "mean_nees_2d": None}


def test_enu_covariances_rotate_each_epoch() -> None:
    p = np.array([llh_to_ecef([LAT, LON, 10.0]), llh_to_ecef([-0.6, 2.5, 300.0]), [np.nan] * 3])
    c_enu = np.array([[4.0, 1.0, 0.5], [1.0, 9.0, -2.0], [0.5, -2.0, 16.0]])
    r0 = rot_enu_ecef(LAT, LON)
    r1 = rot_enu_ecef(-0.6, 2.5)
    c_ecef = np.stack([r0.T @ c_enu @ r0, r1.T @ c_enu @ r1, np.eye(3)])
    out = enu_covariances(c_ecef, p)
    np.testing.assert_allclose(out[0], c_enu, atol=1e-9)
    np.testing.assert_allclose(out[1], c_enu, atol=1e-9)
    assert np.isnan(out[2]).all()


def test_tables_show_coverage_and_nees() -> None:
    entry = {"mean_2d_m": 1.0, "availability": 1.0, "epochs_solved": 10, "coverage_95_2d": 0.9123,
             "mean_nees_2d": 2.345}  # fmt: skip
    text = "\n".join(positioning_table({"window": entry, "wls": {"epochs_solved": 10}}))
    assert "| Inside the 95% ellipse (2D) | 91.2% | n/a |" in text
    assert "| Mean NEES 2D (honest: 2) | 2.35 | n/a |" in text


def test_report_compares_coverage_across_folders(tmp_path: Path) -> None:
    import json

    from skyfactor.experiments.results.folder import read_result_folder

    folders = []
    for name, cov in (("hk", 0.155), ("canyon", 0.9)):
        d = tmp_path / name
        d.mkdir()
        doc = {
            "dataset": name,
            "epochs": 10,
            "methods": {"window": {"coverage_95_2d": cov, "epochs_solved": 10}},
        }
        (d / "metrics.json").write_text(json.dumps(doc))
        folders.append(read_result_folder(d))
    lines = comparison_tables(folders).splitlines()
    at = lines.index("## Inside the 95% ellipse (2D)")
    assert lines[at + 4] == "| window | 15.5% | 90.0% |"
    assert "## Epochs solved" not in lines
