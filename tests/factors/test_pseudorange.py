"""Pseudorange factors: zero error at truth, Jacobians, equality with gtsam.PseudorangeFactor."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.factors import (
    PseudorangeBlock,
    clock_key,
    nlos_pseudorange_factor,
    position_key,
    pseudorange_factor,
)
from skyfactor.gnss.constants import C_MPS
from skyfactor.gnss.measurement import pseudorange_residual
from tests.factor_check import assert_jacobians, assert_zero_error

P_RX = np.array([-2418000.0, 5385000.0, 2405000.0])
B_RX_M = 1234.5
P_SV = np.array([-12000000.0, 20000000.0, 11000000.0])
DT_SV_S = 1.2e-4
DELAY_M = 7.3
KX, KG = position_key(0), clock_key("G", 0)


def _true_pr(p_sv: np.ndarray = P_SV) -> float:
    r0, _ = pseudorange_residual(0.0, P_RX, B_RX_M, p_sv, DT_SV_S, DELAY_M)
    return float(-r0)


def _values(p: np.ndarray = P_RX, b: float = B_RX_M) -> gtsam.Values:
    v = gtsam.Values()
    v.insertPoint3(KX, p)
    v.insert(KG, np.array([b]))
    return v


def _noise(sigma: float = 2.0) -> gtsam.noiseModel.Base:
    return gtsam.noiseModel.Isotropic.Sigma(1, sigma)


def test_los_factor_zero_error_at_truth() -> None:
    f = pseudorange_factor(KX, KG, _true_pr(), P_SV, DT_SV_S, DELAY_M, _noise())
    assert_zero_error(f, _values(), atol=1e-7)
    # ... and not elsewhere: 3 m of clock is 3 m of residual.
    np.testing.assert_allclose(f.unwhitenedError(_values(b=B_RX_M + 3.0)), [-3.0], atol=1e-7)


def test_nlos_factor_subtracts_the_reflection_delay() -> None:
    d_refl = 25.0
    f = nlos_pseudorange_factor(KX, KG, _true_pr() + d_refl, d_refl, P_SV, DT_SV_S, DELAY_M, _noise())
    assert_zero_error(f, _values(), atol=1e-7)
    g = nlos_pseudorange_factor(KX, KG, _true_pr() + d_refl, 0.0, P_SV, DT_SV_S, DELAY_M, _noise())
    np.testing.assert_allclose(g.unwhitenedError(_values()), [d_refl], atol=1e-7)


@pytest.mark.parametrize("offset", [np.zeros(3), np.array([30.0, -20.0, 10.0]), np.array([5e3, 2e3, -4e3])])
def test_los_factor_jacobians_match_numerical(offset: np.ndarray) -> None:
    f = pseudorange_factor(KX, KG, _true_pr(), P_SV, DT_SV_S, DELAY_M, _noise(3.0))
    assert_jacobians(f, _values(P_RX + offset, B_RX_M - 40.0))


def test_block_factors_equal_single_factors_and_share_one_evaluation() -> None:
    rng = np.random.default_rng(1)
    p_sv = P_SV + rng.normal(0.0, 5e6, (6, 3))
    pr = np.array([_true_pr(s) for s in p_sv]) + rng.normal(0.0, 2.0, 6)
    block = PseudorangeBlock(pr, p_sv, DT_SV_S, DELAY_M)
    fs = block.factors(KX, [KG] * 6, [_noise()] * 6)
    v = _values(P_RX + 3.0)
    for k, f in enumerate(fs):
        single = pseudorange_factor(KX, KG, pr[k], p_sv[k], DT_SV_S, DELAY_M, _noise())
        np.testing.assert_allclose(f.unwhitenedError(v), single.unwhitenedError(v), rtol=0, atol=1e-8)
        a_b, b_b = f.linearize(v).jacobian()
        a_s, b_s = single.linearize(v).jacobian()
        np.testing.assert_allclose(a_b, a_s, atol=1e-12)
        np.testing.assert_allclose(b_b, b_s, atol=1e-8)
        assert_jacobians(f, v)
    # The cache follows the position: a new position gives new residuals.
    r_a = fs[0].unwhitenedError(v)
    r_b = fs[0].unwhitenedError(_values(P_RX + 100.0))
    assert abs(r_a[0] - r_b[0]) > 1.0


def test_los_factor_linearisation_equals_gtsam_pseudorange_factor() -> None:
    """GTSAM's PseudorangeFactor: error h - z with h = |p_sv - p| + Sagnac + c (dt_rx - dt_sv), clock in s.

    Its model coincides with ours when the delay is zero; its error is minus our residual, so its linear factor
    (A, b) is ours times -1, with the clock column divided by c (seconds instead of metres).
    """
    pr = _true_pr() - DELAY_M + 4.0  # 4 m of measurement error, no atmosphere in either model
    sigma = 2.5
    ours = pseudorange_factor(KX, KG, pr, P_SV, DT_SV_S, 0.0, _noise(sigma))
    kt = gtsam.symbol("t", 0)
    theirs = gtsam.PseudorangeFactor(KX, kt, pr, P_SV, DT_SV_S, _noise(sigma))
    p = P_RX + np.array([12.0, -7.0, 3.0])
    b_m = B_RX_M + 2.0
    v_ours = _values(p, b_m)
    v_theirs = gtsam.Values()
    v_theirs.insertPoint3(KX, p)
    v_theirs.insert(kt, b_m / C_MPS)
    a_o, b_o = ours.linearize(v_ours).jacobian()
    a_t, b_t = theirs.linearize(v_theirs).jacobian()
    np.testing.assert_allclose(-a_t[:, :3], a_o[:, :3], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(-a_t[:, 3] / C_MPS, a_o[:, 3], rtol=1e-12)
    np.testing.assert_allclose(-b_t, b_o, rtol=0, atol=1e-6 / sigma)
    assert abs(b_o[0]) > 1.0  # a case with a non-trivial residual


def test_block_rejects_mismatched_keys() -> None:
    block = PseudorangeBlock([2e7, 2e7], np.stack([P_SV, P_SV]), 0.0, 0.0)
    with pytest.raises(ConfigError, match="block of 2 rows got 1 clock keys"):
        block.factors(KX, [KG], [_noise(), _noise()])


def test_clock_key_unknown_system() -> None:
    with pytest.raises(ConfigError, match="no clock key for constellation 'X'"):
        clock_key("X")
    assert clock_key("G", 3) != clock_key("C", 3)


def test_block_of_two_positions_equals_single_factors_at_any_values() -> None:
    """A block spanning two epochs (groups), each on its own position key, primed and then moved."""
    rng = np.random.default_rng(2)
    p_sv = P_SV + rng.normal(0.0, 5e6, (7, 3))
    pr = np.array([_true_pr(s) for s in p_sv]) + rng.normal(0.0, 2.0, 7)
    group = [0, 0, 0, 0, 1, 1, 1]
    kx1, kg1 = position_key(1), clock_key("G", 1)
    p1 = P_RX + np.array([40.0, -15.0, 8.0])
    block = PseudorangeBlock(pr, p_sv, DT_SV_S, DELAY_M, group=group)
    assert block.n_groups == 2 and block.bounds == [0, 4, 7]
    fs = block.factors([KX, kx1], [KG] * 4 + [kg1] * 3, [_noise()] * 7)
    r_primed, _ = block.at(np.stack([P_RX, p1]))
    for shift in (0.0, 25.0):  # primed positions, then positions the block has not seen
        v = _values(P_RX + shift)
        v.insertPoint3(kx1, p1 - shift)
        v.insert(kg1, np.array([B_RX_M + 7.0]))
        for k, f in enumerate(fs):
            kp, kc = (KX, KG) if group[k] == 0 else (kx1, kg1)
            single = pseudorange_factor(kp, kc, pr[k], p_sv[k], DT_SV_S, DELAY_M, _noise())
            np.testing.assert_allclose(f.unwhitenedError(v), single.unwhitenedError(v), rtol=0, atol=1e-8)
            a_b, b_b = f.linearize(v).jacobian()
            a_s, b_s = single.linearize(v).jacobian()
            np.testing.assert_allclose(a_b, a_s, atol=1e-12)
            np.testing.assert_allclose(b_b, b_s, atol=1e-8)
    # Arrays handed out by at() are snapshots: re-evaluations made new ones.
    np.testing.assert_array_equal(r_primed, block.residual_m(np.stack([P_RX, p1]), 0.0))
    r_b = block.residual_m(np.stack([P_RX, p1]), np.r_[np.full(4, B_RX_M), np.full(3, B_RX_M + 7.0)])
    np.testing.assert_allclose(r_b, r_primed - np.r_[np.full(4, B_RX_M), np.full(3, B_RX_M + 7.0)], atol=1e-8)


def test_block_rejects_bad_groups_keys_and_positions() -> None:
    p_sv = np.stack([P_SV] * 3)
    with pytest.raises(ConfigError, match="groups must be non-negative and non-decreasing"):
        PseudorangeBlock([2e7] * 3, p_sv, 0.0, 0.0, group=[0, 1, 0])
    block = PseudorangeBlock([2e7] * 3, p_sv, 0.0, 0.0, group=[0, 1, 1])
    with pytest.raises(ConfigError, match="block of 2 positions got 1 position keys"):
        block.factors([KX], [KG] * 3, [_noise()] * 3)
    with pytest.raises(ConfigError, match=r"block of 2 positions got positions of shape \(3, 3\)"):
        block.at(np.zeros((3, 3)))
