"""Motion and clock factors: zero error on the model, Jacobians against numerical derivatives, covariances."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from gtsam.utils.numerical_derivative import numericalDerivative41, numericalDerivative42

from skyfactor.errors import ConfigError
from skyfactor.factors.doppler import drift_key, velocity_key
from skyfactor.factors.motion import clock_covariance, clock_factor, wna_covariance, wna_factor
from skyfactor.factors.pseudorange import clock_key, position_key
from skyfactor.gnss.frames import rot_enu_ecef

ROT = rot_enu_ecef(np.deg2rad(22.3), np.deg2rad(114.18))
Q = np.array([1.0, 1.0, 0.1])


def test_wna_zero_on_constant_velocity_and_jacobians() -> None:
    keys = [position_key(0), velocity_key(0), position_key(1), velocity_key(1)]
    f = wna_factor(*keys, 0.5, Q, ROT)
    p0, v0 = np.array([1.0, 2.0, 3.0]), np.array([4.0, -5.0, 6.0])

    def vals(a, b, c, d) -> gtsam.Values:
        out = gtsam.Values()
        for k, x in zip(keys, (a, b, c, d), strict=True):
            out.insert(k, x)
        return out

    assert np.allclose(f.unwhitenedError(vals(p0, v0, p0 + 0.5 * v0, v0)), 0.0)
    p1, v1 = p0 + np.array([3.0, 0.0, 1.0]), v0 + 1.0
    jac = f.linearize(vals(p0, v0, p1, v1)).jacobian()[0]
    # GTSAM whitens: A = R J with R the square-root information of the noise model.
    j = np.linalg.solve(f.noiseModel().R(), jac)

    def err(a, b, c, d):
        return np.asarray(f.unwhitenedError(vals(a, b, c, d)))

    np.testing.assert_allclose(j[:, 0:3], numericalDerivative41(err, p0, v0, p1, v1), atol=1e-8)
    np.testing.assert_allclose(j[:, 3:6], numericalDerivative42(err, p0, v0, p1, v1), atol=1e-8)


def test_wna_covariance_separates_horizontal_and_vertical() -> None:
    cov = wna_covariance(2.0, [1.0, 1.0, 0.1], ROT)
    enu_pos = ROT @ cov[:3, :3] @ ROT.T
    np.testing.assert_allclose(np.diag(enu_pos), np.array([1.0, 1.0, 0.1]) * 8.0 / 3.0)
    np.testing.assert_allclose(ROT @ cov[3:, 3:] @ ROT.T, np.diag([2.0, 2.0, 0.2]), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(cov) > 0.0)
    with pytest.raises(ConfigError, match="positive time step"):
        wna_covariance(0.0, Q, ROT)


def test_clock_covariance_matches_simulated_process() -> None:
    rng = np.random.default_rng(7)
    qb, qd, dt, n_sub, n = 0.5, 2.0, 1.0, 50, 20000
    h = dt / n_sub
    # Simulate two biases with their own random walks, driven by one drifting oscillator.
    b = np.zeros((n, 2))
    d = np.zeros(n)
    for _ in range(n_sub):
        b += d[:, None] * h + np.sqrt(qb * h) * rng.standard_normal((n, 2))
        d += np.sqrt(qd * h) * rng.standard_normal(n)
    emp = np.cov(np.column_stack([b, d]).T)
    np.testing.assert_allclose(emp, clock_covariance(2, dt, qb, qd), atol=0.05)


def test_clock_factor_zero_on_model() -> None:
    kb0, kb1 = [clock_key("G", 0), clock_key("C", 0)], [clock_key("G", 1), clock_key("C", 1)]
    f = clock_factor(kb0, drift_key(0), kb1, drift_key(1), 2.0, 1.0, 0.1)
    v = gtsam.Values()
    for k, x in zip(kb0 + kb1, [100.0, 130.0, 220.0, 250.0], strict=True):
        v.insert(k, np.array([x]))
    v.insert(drift_key(0), np.array([60.0]))
    v.insert(drift_key(1), np.array([60.0]))
    assert np.allclose(f.unwhitenedError(v), 0.0)
    v.update(drift_key(1), np.array([61.0]))
    assert np.allclose(f.unwhitenedError(v), [0.0, 0.0, 1.0])
    with pytest.raises(ConfigError, match="same"):
        clock_factor(kb0, drift_key(0), kb1[:1], drift_key(1), 2.0, 1.0, 0.1)
