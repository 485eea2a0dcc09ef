"""Doppler factor: zero error at the true state, Jacobians against numerical derivatives, conversion."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from gtsam.utils.numerical_derivative import (
    numericalDerivative31,
    numericalDerivative32,
    numericalDerivative33,
)

from skyfactor.factors.doppler import (
    DopplerBlock,
    doppler_factor,
    drift_key,
    range_rate_from_doppler_mps,
    velocity_key,
)
from skyfactor.factors.pseudorange import position_key
from skyfactor.gnss.constants import C_MPS, FREQ_L1_HZ
from skyfactor.gnss.frames import llh_to_ecef
from skyfactor.gnss.measurement import range_rate_residual

P_RX = llh_to_ecef([np.deg2rad(22.3), np.deg2rad(114.18), 10.0])
V_RX = np.array([3.0, -7.0, 1.5])
P_SV = np.array([-1.1e7, 2.2e7, 9.0e6])
V_SV = np.array([1800.0, 900.0, -2500.0])
DDT = 1e-9
KX, KV, KD = position_key(2), velocity_key(2), drift_key(2)


def rr_true(d_mps: float) -> float:
    r, _ = range_rate_residual(0.0, P_RX, V_RX, d_mps, P_SV, V_SV, DDT)
    return float(-r)


def values(p: np.ndarray, v: np.ndarray, d: np.ndarray) -> gtsam.Values:
    out = gtsam.Values()
    out.insert(KX, p)
    out.insert(KV, v)
    out.insert(KD, d)
    return out


def test_range_rate_from_doppler() -> None:
    rr = range_rate_from_doppler_mps([1000.0, np.nan, 5.0], [FREQ_L1_HZ, FREQ_L1_HZ, 0.0])
    assert rr[0] == pytest.approx(-1000.0 * C_MPS / FREQ_L1_HZ)
    assert np.isnan(rr[1]) and np.isnan(rr[2])


def test_zero_error_at_true_state() -> None:
    f = doppler_factor(KX, KV, KD, rr_true(55.0), P_SV, V_SV, DDT, gtsam.noiseModel.Isotropic.Sigma(1, 0.3))
    assert f.unwhitenedError(values(P_RX, V_RX, np.array([55.0])))[0] == pytest.approx(0.0, abs=1e-9)
    assert f.unwhitenedError(values(P_RX, V_RX, np.array([56.0])))[0] == pytest.approx(-1.0, abs=1e-9)


def test_jacobians_match_numerical_derivatives() -> None:
    f = doppler_factor(KX, KV, KD, rr_true(55.0) + 0.4, P_SV, V_SV, DDT, gtsam.noiseModel.Unit.Create(1))
    p, v, d = P_RX + np.array([30.0, -20.0, 10.0]), V_RX + 1.0, np.array([50.0])
    jac = f.linearize(values(p, v, d)).jacobian()[0]

    def err(pp: np.ndarray, vv: np.ndarray, dd: np.ndarray) -> np.ndarray:
        return np.asarray(f.unwhitenedError(values(pp, vv, dd)))

    np.testing.assert_allclose(
        jac[:, 0:3], numericalDerivative31(err, p, v, d, delta=1e-3), rtol=1e-5, atol=1e-11
    )
    np.testing.assert_allclose(
        jac[:, 3:6], numericalDerivative32(err, p, v, d, delta=1e-3), rtol=1e-6, atol=1e-9
    )
    np.testing.assert_allclose(jac[:, 6:7], numericalDerivative33(err, p, v, d, delta=1e-3), rtol=1e-9)


def test_block_factors_share_one_evaluation() -> None:
    block = DopplerBlock(
        [rr_true(0.0)] * 2, np.stack([P_SV, P_SV * 1.01]), np.stack([V_SV, V_SV]), [DDT, DDT]
    )
    fs = block.factors(KX, KV, KD, [gtsam.noiseModel.Unit.Create(1)] * 2)
    vals = values(P_RX, V_RX, np.array([0.0]))
    e = [float(f.unwhitenedError(vals)[0]) for f in fs]
    assert e[0] == pytest.approx(0.0, abs=1e-9)
    assert e[1] == pytest.approx(float(block.residual_mps(P_RX, V_RX, 0.0)[1]), abs=1e-12)
    assert abs(e[1]) > 1e-3  # the second satellite moved: a row-mixing bug would give 0
