"""Atmospheric delays: Klobuchar broadcast ionosphere and Saastamoinen troposphere (RTKLIB-compatible forms).

Both return delays in metres that are *added* to the modelled range. Inputs are vectorised over satellites.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .constants import C_MPS, FREQ_L1_HZ

__all__ = [
    "KLOBUCHAR_DEFAULT",
    "iono_scale_to",
    "klobuchar_l1_delay_m",
    "saastamoinen_delay_m",
]

FloatArray = npt.NDArray[np.float64]

KLOBUCHAR_DEFAULT = np.array(
    [0.1118e-07, -0.7451e-08, -0.5961e-07, 0.1192e-06, 0.1167e06, -0.2294e06, -0.1311e06, 0.1049e07]
)
"""Klobuchar coefficients alpha0..3, beta0..3 used when a navigation file has none (RTKLIB's default, 2004/1/1)."""


def klobuchar_l1_delay_m(
    iono8: npt.ArrayLike | None,
    lat_rad: npt.ArrayLike,
    lon_rad: npt.ArrayLike,
    el_rad: npt.ArrayLike,
    az_rad: npt.ArrayLike,
    tow_s: npt.ArrayLike,
    h_m: npt.ArrayLike = 0.0,
) -> FloatArray:
    """Klobuchar ionospheric delay on GPS L1 [m] (IS-GPS-200 20.3.3.5.2.5).

    ``iono8`` = (alpha0..3, beta0..3) in the navigation-file units (s, s/semicircle^n); ``None`` or all zeros
    selects :data:`KLOBUCHAR_DEFAULT`. ``tow_s`` is GPS seconds of week. Satellites at or below the horizon, or a
    receiver more than 1 km below the ellipsoid (an unset position), get 0. Scale by
    :func:`iono_scale_to` for other carriers. Position and time arguments broadcast with the satellites.
    """
    ion = KLOBUCHAR_DEFAULT if iono8 is None else np.asarray(iono8, dtype=np.float64)
    if ion.shape != (8,) or not np.any(ion != 0.0):
        ion = KLOBUCHAR_DEFAULT
    el = np.asarray(el_rad, dtype=np.float64)
    az = np.asarray(az_rad, dtype=np.float64)
    lat_rad = np.asarray(lat_rad, dtype=np.float64)
    lon_rad = np.asarray(lon_rad, dtype=np.float64)
    tow_s = np.asarray(tow_s, dtype=np.float64)
    el_sc = el / np.pi
    psi = 0.0137 / (el_sc + 0.11) - 0.022
    phi = np.clip(lat_rad / np.pi + psi * np.cos(az), -0.416, 0.416)
    lam = lon_rad / np.pi + psi * np.sin(az) / np.cos(phi * np.pi)
    phi_m = phi + 0.064 * np.cos((lam - 1.617) * np.pi)
    tt = 43200.0 * lam + tow_s
    tt = tt - np.floor(tt / 86400.0) * 86400.0
    f = 1.0 + 16.0 * (0.53 - el_sc) ** 3
    amp = ion[0] + phi_m * (ion[1] + phi_m * (ion[2] + phi_m * ion[3]))
    per = ion[4] + phi_m * (ion[5] + phi_m * (ion[6] + phi_m * ion[7]))
    amp = np.maximum(amp, 0.0)
    per = np.maximum(per, 72000.0)
    x = 2.0 * np.pi * (tt - 50400.0) / per
    delay_s = np.where(np.abs(x) < 1.57, 5e-9 + amp * (1.0 + x * x * (-0.5 + x * x / 24.0)), 5e-9)
    valid = (el > 0.0) & (np.asarray(h_m, dtype=np.float64) >= -1e3)
    return np.asarray(np.where(valid, C_MPS * f * delay_s, 0.0), dtype=np.float64)


def iono_scale_to(freq_hz: npt.ArrayLike) -> FloatArray:
    """Factor ``(f_L1 / f)^2`` taking an L1 ionospheric group delay to carrier ``freq_hz``."""
    return np.asarray((FREQ_L1_HZ / np.asarray(freq_hz, dtype=np.float64)) ** 2)


def saastamoinen_delay_m(
    lat_rad: npt.ArrayLike,
    h_m: npt.ArrayLike,
    el_rad: npt.ArrayLike,
    humidity: float = 0.7,
    temp0_c: float = 15.0,
) -> FloatArray:
    """Saastamoinen tropospheric delay [m] with a standard atmosphere (RTKLIB's ``tropmodel``).

    Pressure ``1013.25 (1 - 2.2557e-5 h)^5.2568`` hPa, temperature ``temp0 - 6.5e-3 h`` deg C, water-vapour
    pressure from ``humidity``; hydrostatic + wet zenith delays mapped by ``1 / cos(z)``. Heights outside
    [-100 m, 10 km] or satellites at or below the horizon get 0. All arguments broadcast.
    """
    el = np.asarray(el_rad, dtype=np.float64)
    lat = np.asarray(lat_rad, dtype=np.float64)
    h = np.asarray(h_m, dtype=np.float64)
    valid = (el > 0.0) & (h >= -100.0) & (h <= 1e4)
    hgt = np.clip(h, 0.0, 1e4)
    pres = 1013.25 * (1.0 - 2.2557e-5 * hgt) ** 5.2568
    temp = temp0_c - 6.5e-3 * hgt + 273.16
    e = 6.108 * humidity * np.exp((17.15 * temp - 4684.0) / (temp - 38.45))
    cosz = np.cos(np.where(el > 0.0, np.pi / 2.0 - el, 0.0))
    trph = 0.0022768 * pres / (1.0 - 0.00266 * np.cos(2.0 * lat) - 0.00028 * hgt / 1e3) / cosz
    trpw = 0.002277 * (1255.0 / temp + 0.05) * e / cosz
    return np.asarray(np.where(valid, trph + trpw, 0.0), dtype=np.float64)
