"""Coordinate frames: ECEF WGS-84 [m], geodetic (lat, lon [rad], h [m] ellipsoidal) and local ENU.

Angles are radians here; degrees only at the edges (files, CLI, plots).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .constants import WGS84_A_M, WGS84_E2

__all__ = [
    "ecef_to_enu",
    "ecef_to_llh",
    "el_az",
    "el_az_records",
    "enu_to_ecef",
    "llh_to_ecef",
    "rot_enu_ecef",
]

FloatArray = npt.NDArray[np.float64]


def llh_to_ecef(llh: npt.ArrayLike) -> FloatArray:
    """ECEF [m] of geodetic ``(lat_rad, lon_rad, h_m)``; shape ``(3,)`` or ``(N, 3)``."""
    a = np.asarray(llh, dtype=np.float64)
    lat, lon, h = a[..., 0], a[..., 1], a[..., 2]
    s, c = np.sin(lat), np.cos(lat)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s * s)
    x = (n + h) * c * np.cos(lon)
    y = (n + h) * c * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * s
    return np.stack([x, y, z], axis=-1)


def ecef_to_llh(p_ecef_m: npt.ArrayLike) -> FloatArray:
    """Geodetic ``(lat_rad, lon_rad, h_m)`` of ECEF [m]; shape ``(3,)`` or ``(N, 3)``.

    Fixed-point iteration on latitude (converges to < 1e-12 rad in a few steps anywhere above the core).
    """
    p = np.asarray(p_ecef_m, dtype=np.float64)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    r2 = x * x + y * y
    zk = z.copy() if isinstance(z, np.ndarray) else np.float64(z)
    v = np.full_like(np.asarray(r2), WGS84_A_M)
    for _ in range(12):
        rr = np.sqrt(r2 + zk * zk)
        sinp = np.divide(zk, rr, out=np.zeros_like(rr), where=rr > 0.0)
        v = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sinp * sinp)
        z_next = z + v * WGS84_E2 * sinp
        done = bool(np.all(np.abs(z_next - zk) < 1e-6))  # 1 um in z: latitude converged to < 1e-13 rad
        zk = z_next
        if done:
            break
    lat = np.where(r2 > 1e-12, np.arctan(zk / np.sqrt(np.maximum(r2, 1e-300))), np.sign(z) * np.pi / 2.0)
    lon = np.where(r2 > 1e-12, np.arctan2(y, x), 0.0)
    h = np.sqrt(r2 + zk * zk) - v
    return np.stack([lat, lon, h], axis=-1)


def rot_enu_ecef(lat_rad: float, lon_rad: float) -> FloatArray:
    """Rotation ``R_enu_ecef`` (3x3) taking ECEF vectors into the ENU frame at ``(lat, lon)``."""
    sl, cl = np.sin(lat_rad), np.cos(lat_rad)
    so, co = np.sin(lon_rad), np.cos(lon_rad)
    return np.array(
        [
            [-so, co, 0.0],
            [-sl * co, -sl * so, cl],
            [cl * co, cl * so, sl],
        ]
    )


def ecef_to_enu(p_ecef_m: npt.ArrayLike, origin_ecef_m: npt.ArrayLike) -> FloatArray:
    """ENU [m] of ECEF points relative to an ECEF origin; shape ``(3,)`` or ``(N, 3)``."""
    o = np.asarray(origin_ecef_m, dtype=np.float64)
    llh = ecef_to_llh(o)
    r = rot_enu_ecef(float(llh[0]), float(llh[1]))
    return np.asarray((np.asarray(p_ecef_m, dtype=np.float64) - o) @ r.T)


def enu_to_ecef(p_enu_m: npt.ArrayLike, origin_ecef_m: npt.ArrayLike) -> FloatArray:
    """ECEF [m] of ENU points relative to an ECEF origin; shape ``(3,)`` or ``(N, 3)``."""
    o = np.asarray(origin_ecef_m, dtype=np.float64)
    llh = ecef_to_llh(o)
    r = rot_enu_ecef(float(llh[0]), float(llh[1]))
    return np.asarray(np.asarray(p_enu_m, dtype=np.float64) @ r + o)


def el_az(p_rx_ecef_m: npt.ArrayLike, p_sv_ecef_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Elevation and azimuth [rad] (azimuth clockwise from north in [0, 2 pi)) of satellites seen from a receiver.

    ``p_rx_ecef_m`` is ``(3,)``; ``p_sv_ecef_m`` is ``(N, 3)``. A receiver at the Earth's centre (an
    uninitialised position) gets elevation pi/2 for every satellite, as RTKLIB does.
    """
    rx = np.asarray(p_rx_ecef_m, dtype=np.float64)
    sv = np.atleast_2d(np.asarray(p_sv_ecef_m, dtype=np.float64))
    if float(np.dot(rx, rx)) < 1.0:
        n = sv.shape[0]
        return np.full(n, np.pi / 2.0), np.zeros(n)
    llh = ecef_to_llh(rx)
    r = rot_enu_ecef(float(llh[0]), float(llh[1]))
    d = sv - rx
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    enu = u @ r.T
    el = np.arcsin(np.clip(enu[:, 2], -1.0, 1.0))
    az = np.mod(np.arctan2(enu[:, 0], enu[:, 1]), 2.0 * np.pi)
    return el, az


def el_az_records(
    p_rx_ecef_m: npt.ArrayLike, p_sv_ecef_m: npt.ArrayLike, llh_rx: npt.ArrayLike | None = None
) -> tuple[FloatArray, FloatArray]:
    """Elevation and azimuth [rad] of M satellites, each seen from its own receiver position (both (M, 3)).

    ``llh_rx`` (M, 3) may pass the receivers' geodetic coordinates when known. A receiver at the Earth's centre
    (not yet initialised) sees its satellite at the zenith (azimuth 0), as in :func:`el_az` and RTKLIB.
    """
    rx = np.asarray(p_rx_ecef_m, dtype=np.float64)
    sv = np.asarray(p_sv_ecef_m, dtype=np.float64)
    if rx.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    llh = ecef_to_llh(rx) if llh_rx is None else np.asarray(llh_rx, dtype=np.float64)
    lat, lon = llh[:, 0], llh[:, 1]
    d = sv - rx
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    e = -so * u[:, 0] + co * u[:, 1]
    n = -sl * co * u[:, 0] - sl * so * u[:, 1] + cl * u[:, 2]
    up = cl * co * u[:, 0] + cl * so * u[:, 1] + sl * u[:, 2]
    unset = np.einsum("ij,ij->i", rx, rx) < 1.0
    el = np.where(unset, np.pi / 2.0, np.arcsin(np.clip(up, -1.0, 1.0)))
    az = np.where(unset, 0.0, np.mod(np.arctan2(e, n), 2.0 * np.pi))
    return el, az
