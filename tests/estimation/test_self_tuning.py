"""Self-tuned pseudorange noise: the variance factor and the correlation time recovered from seeded residuals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skyfactor.estimation.self_tuning import (
    correlation_inflation,
    residual_correlation,
    tune_noise,
    variance_factor,
)


def _ar1(n_sat: int, n_ep: int, rho: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Whitened residuals of ``n_sat`` satellites over ``n_ep`` 1-s epochs, AR(1) with lag-one correlation rho."""
    rng = np.random.default_rng(seed)
    z = np.zeros((n_ep, n_sat))
    z[0] = rng.standard_normal(n_sat)
    for k in range(1, n_ep):
        z[k] = rho * z[k - 1] + math.sqrt(1.0 - rho * rho) * rng.standard_normal(n_sat)
    sat = np.tile(np.array([f"G{j + 1:02d}" for j in range(n_sat)]), n_ep)
    t = np.repeat(np.arange(n_ep, dtype=float), n_sat)
    return z.ravel(), sat, t


def test_variance_factor_recovers_the_scale_and_resists_outlier_epochs() -> None:
    rng = np.random.default_rng(3)
    dof = rng.integers(2, 12, size=4000)
    chi2 = 4.0 * rng.chisquare(dof)
    s2, n = variance_factor(chi2, dof)
    assert n == 4000 and s2 == pytest.approx(4.0, rel=0.05)
    chi2[:200] *= 100.0  # 5 % NLOS epochs
    assert variance_factor(chi2, dof)[0] == pytest.approx(4.0, rel=0.15)
    assert variance_factor(chi2, np.zeros_like(dof)) == (1.0, 0)  # no redundancy: no information


def test_residual_correlation_of_an_ar1_process() -> None:
    z, sat, t = _ar1(8, 600, 0.9, seed=4)
    rho, pairs = residual_correlation(z, sat, t, 1.0)
    assert pairs == 8 * 599
    assert rho == pytest.approx(0.9, abs=0.02)
    white, _ = residual_correlation(*_ar1(8, 600, 0.0, seed=5), 1.0)
    assert white < 0.05
    # A satellite lost for a while: the pair across the gap is not a lag-one pair.
    keep = ~((t >= 100) & (t < 110))
    assert residual_correlation(z[keep], sat[keep], t[keep], 1.0)[1] == 8 * 599 - 8 * 11


def test_inflation_makes_the_information_per_second_rate_independent() -> None:
    tau = 12.0
    g1, g5, g10 = correlation_inflation(np.array([1.0, 0.2, 0.1]), tau)
    # Information per second (rate / g) is the same at 1, 5 and 10 Hz (to the AR(1) discretisation).
    assert 5.0 / g5 == pytest.approx(1.0 / g1, rel=0.01)
    assert 10.0 / g10 == pytest.approx(1.0 / g1, rel=0.01)
    assert g1 == pytest.approx(2.0 * tau, rel=0.01)  # 2 tau / dt for dt << tau
    np.testing.assert_allclose(correlation_inflation(np.array([600.0, 0.0, np.nan]), tau), [1.0, 1.0, 1.0])
    np.testing.assert_allclose(correlation_inflation(np.array([0.2, 1.0]), 0.0), [1.0, 1.0])  # white


def test_tune_noise_turns_the_correlation_into_a_time() -> None:
    z, sat, t = _ar1(20, 1500, math.exp(-1.0 / 15.0), seed=6)
    t_ep = np.arange(1500, dtype=float)
    rng = np.random.default_rng(7)
    dof = np.full(1500, 4)
    tun = tune_noise(2.0 * rng.chisquare(dof), dof, z, sat, t, t_ep)
    assert tun.interval_s == 1.0 and tun.epochs == 1500
    assert tun.variance_factor == pytest.approx(2.0, rel=0.15)
    assert tun.correlation_time_s == pytest.approx(15.0, rel=0.25)
