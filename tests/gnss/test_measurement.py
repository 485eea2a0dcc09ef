import numpy as np

from skyfactor.gnss.constants import C_MPS, OMEGA_E_RADPS
from skyfactor.gnss.measurement import geometric_range_m, pseudorange_residual, range_rate_residual

RNG = np.random.default_rng(7)
P_RX = np.array([-2419238.3, 5385485.9, 2405339.2])
P_SV = np.array([[3807635.3, 17273936.2, 20466396.9], [-21492990.7, 15274978.9, 3166185.3]])


def test_sagnac_term_and_zero_residual_at_truth():
    rho, u = geometric_range_m(P_RX, P_SV)
    sag = OMEGA_E_RADPS * (P_SV[:, 0] * P_RX[1] - P_SV[:, 1] * P_RX[0]) / C_MPS
    np.testing.assert_allclose(rho, np.linalg.norm(P_SV - P_RX, axis=1) + sag, rtol=0, atol=1e-6)
    assert np.all(np.abs(sag) < 40.0) and np.any(np.abs(sag) > 1.0)  # tens of metres at most
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
    b, dts, delay = 1234.5, np.array([1e-4, -2e-4]), np.array([3.0, 7.0])
    pr = rho + b - C_MPS * dts + delay
    r, _ = pseudorange_residual(pr, P_RX, b, P_SV, dts, delay)
    np.testing.assert_allclose(r, 0.0, atol=1e-6)


def test_pseudorange_jacobian_against_central_differences():
    pr = np.array([2.2e7, 2.1e7])
    _, j = pseudorange_residual(pr, P_RX, 10.0, P_SV, 0.0, 0.0)
    h = 1.0  # ranges are ~2e7 m: a larger step keeps round-off (eps * rho / h) below the tolerance
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        rp, _ = pseudorange_residual(pr, P_RX + d, 10.0, P_SV, 0.0, 0.0)
        rm, _ = pseudorange_residual(pr, P_RX - d, 10.0, P_SV, 0.0, 0.0)
        np.testing.assert_allclose((rp - rm) / (2 * h), j[:, k], atol=1e-9)


def test_range_rate_jacobian_against_central_differences_and_zero_at_truth():
    v_rx = np.array([3.0, -1.0, 0.5])
    v_sv = RNG.normal(0, 2000, size=(2, 3))
    r0, j = range_rate_residual(0.0, P_RX, v_rx, 0.0, P_SV, v_sv, 0.0)
    rate = -r0  # residual of a zero measurement is minus the model
    r_truth, _ = range_rate_residual(rate, P_RX, v_rx, 0.0, P_SV, v_sv, 0.0)
    np.testing.assert_allclose(r_truth, 0.0, atol=1e-9)
    h = 1e-3
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        rp, _ = range_rate_residual(0.0, P_RX, v_rx + d, 0.0, P_SV, v_sv, 0.0)
        rm, _ = range_rate_residual(0.0, P_RX, v_rx - d, 0.0, P_SV, v_sv, 0.0)
        np.testing.assert_allclose((rp - rm) / (2 * h), j[:, k], atol=1e-9)
