"""The pseudorange measurement equation, written once.

WLS, RAIM, every GTSAM factor and the simulator's consistency checks call :func:`pseudorange_residual`, so they
cannot disagree. Vectorised: arrays broadcast over leading dimensions (satellites, or records of many epochs).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .constants import C_MPS, OMEGA_E_RADPS

__all__ = ["geometric_range_m", "pseudorange_residual", "range_rate_residual"]

FloatArray = npt.NDArray[np.float64]


def geometric_range_m(
    p_rx_ecef_m: npt.ArrayLike, p_sv_ecef_m: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Range with the Sagnac term, ``|p_sv - p_rx| + omega_e (x_sv y_rx - y_sv x_rx) / c`` [m], and unit vectors.

    ``p_sv_ecef_m`` is the satellite at transmission in the ECEF frame of the transmission time (not rotated),
    which is what the Sagnac term accounts for. Returns ``(range_m (...,), u (..., 3))`` with ``u`` the unit
    vector from receiver to satellite.
    """
    rx = np.asarray(p_rx_ecef_m, dtype=np.float64)
    sv = np.asarray(p_sv_ecef_m, dtype=np.float64)
    d = sv - rx
    rho = np.sqrt(np.sum(d * d, axis=-1))
    u = d / rho[..., None]
    sagnac = OMEGA_E_RADPS * (sv[..., 0] * rx[..., 1] - sv[..., 1] * rx[..., 0]) / C_MPS
    return rho + sagnac, u


def pseudorange_residual(
    pr_m: npt.ArrayLike,
    p_rx_ecef_m: npt.ArrayLike,
    b_rx_m: npt.ArrayLike,
    p_sv_ecef_m: npt.ArrayLike,
    dt_sv_s: npt.ArrayLike,
    delay_m: npt.ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """Pseudorange residual and its Jacobian with respect to the receiver position.

    ``r = rho - (|p_sv - p_rx| + omega_e (x_sv y_rx - y_sv x_rx) / c + b_rx - c dt_sv + delay)``

    - ``pr_m``: pseudorange already corrected for the satellite group delay (and, for corrected NLOS
      measurements, for the estimated reflection delay) [m];
    - ``p_rx_ecef_m`` (..., 3) receiver ECEF [m]; ``b_rx_m`` receiver clock of the satellite's constellation [m];
    - ``p_sv_ecef_m`` (..., 3) satellite ECEF at transmission (not rotated) [m]; ``dt_sv_s`` satellite clock [s];
    - ``delay_m``: ionosphere + troposphere [m], held fixed at the point where they were evaluated.

    Returns ``(r (...,), J (..., 3))`` with ``J = dr / dp_rx = u - (omega_e / c) (-y_sv, x_sv, 0)``; the
    Jacobian with respect to ``b_rx_m`` is ``-1``.
    """
    sv = np.asarray(p_sv_ecef_m, dtype=np.float64)
    model_range, u = geometric_range_m(p_rx_ecef_m, sv)
    r = np.asarray(pr_m) - (
        model_range + np.asarray(b_rx_m) - C_MPS * np.asarray(dt_sv_s) + np.asarray(delay_m)
    )
    k = OMEGA_E_RADPS / C_MPS
    d_sagnac = np.stack([-sv[..., 1] * k, sv[..., 0] * k, np.zeros_like(sv[..., 0])], axis=-1)
    return np.asarray(r, dtype=np.float64), u - d_sagnac


def range_rate_residual(
    rr_mps: npt.ArrayLike,
    p_rx_ecef_m: npt.ArrayLike,
    v_rx_ecef_mps: npt.ArrayLike,
    d_rx_mps: npt.ArrayLike,
    p_sv_ecef_m: npt.ArrayLike,
    v_sv_ecef_mps: npt.ArrayLike,
    ddt_sv_sps: npt.ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """Range-rate (Doppler) residual and its Jacobian with respect to the receiver velocity.

    ``r = rr - (u . (v_sv - v_rx) + omega_e/c (vy_sv x_rx + y_sv vx_rx - vx_sv y_rx - x_sv vy_rx) + d_rx - c ddt_sv)``

    ``rr_mps = -D lambda`` is the measured range rate [m/s] (RINEX Doppler ``D`` [Hz] is positive for an
    approaching satellite); ``d_rx_mps`` the receiver clock drift [m/s]. Returns ``(r, J_v)`` with
    ``J_v = dr / dv_rx = u + (omega_e / c) (-y_sv, x_sv, 0)``; ``dr / dd_rx = -1``.
    """
    rx = np.asarray(p_rx_ecef_m, dtype=np.float64)
    vrx = np.asarray(v_rx_ecef_mps, dtype=np.float64)
    sv = np.asarray(p_sv_ecef_m, dtype=np.float64)
    vsv = np.asarray(v_sv_ecef_mps, dtype=np.float64)
    d = sv - rx
    u = d / np.sqrt(np.sum(d * d, axis=-1))[..., None]
    k = OMEGA_E_RADPS / C_MPS
    rate = np.sum(u * (vsv - vrx), axis=-1) + k * (
        vsv[..., 1] * rx[..., 0]
        + sv[..., 1] * vrx[..., 0]
        - vsv[..., 0] * rx[..., 1]
        - sv[..., 0] * vrx[..., 1]
    )
    r = np.asarray(rr_mps) - (rate + np.asarray(d_rx_mps) - C_MPS * np.asarray(ddt_sv_sps))
    j_v = u + np.stack([-sv[..., 1] * k, sv[..., 0] * k, np.zeros_like(sv[..., 0])], axis=-1)
    return np.asarray(r, dtype=np.float64), j_v
