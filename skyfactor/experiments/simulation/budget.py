"""The world's error budget: what the truth has and the receiver's models do not (:class:`.scene.ErrorBudget`).

The receiver removes the broadcast Klobuchar ionosphere (nav-file coefficients), a standard-atmosphere
Saastamoinen troposphere mapped by ``1 / sin(el)``, and computes orbits and clocks from the broadcast
ephemerides. The truth differs from each:

- **ionosphere** :class:`IonosphereTruth`: the vertical delay at the pierce point is Klobuchar's scaled by a
  per-recording ratio ``r`` (``1 / (1 - f)`` or ``1 / (1 + f)``, ``f`` the residual fraction, so the residual
  after the receiver's correction is ``f`` of the true delay), plus travelling structure
  ``s(x, t) = r I_kb,v  sum_i a_i sin(k_i . x_ipp - w_i t + phi_i)`` of RMS ``iono_structure_fraction`` and a
  residual horizontal gradient that Klobuchar's model misses;
  slant delay = Klobuchar's obliquity factor times the vertical one, scaled by ``(f_L1 / f)^2``;
- **troposphere** :func:`tropo_truth_m`: Saastamoinen zenith delays from the scene's weather (pressure,
  temperature, humidity) plus a random-walk wet part, mapped with Black and Eisner (1984)
  ``m(el) = 1.001 / sqrt(0.002001 + sin^2 el)``;
- **broadcast ephemerides** :class:`SisreModel`: per satellite a signal-in-space range error, constant plus a
  slow sinusoid, with the per-constellation RMS of the scene;
- **diffraction** :func:`knife_edge_loss_db`: ITU-R P.526-15 eq. (31) ``J(nu)``.

The sensors' calibration errors are drawn by :func:`draw_calibration`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...gnss.atmosphere import klobuchar_l1_delay_m, saastamoinen_delay_m
from .scene import ErrorBudget

__all__ = [
    "CalibrationErrors",
    "IonosphereTruth",
    "SisreModel",
    "bds_orbit_kind",
    "draw_calibration",
    "knife_edge_loss_db",
    "tropo_truth_m",
]

FloatArray = npt.NDArray[np.float64]

_BDS_GEO = frozenset({1, 2, 3, 4, 5, 59, 60, 61, 62, 63})
_BDS_IGSO = frozenset({6, 7, 8, 9, 10, 13, 16, 31, 38, 39, 40, 56})
_EARTH_RADIUS_KM = 6371.0


def bds_orbit_kind(sat: str) -> str:
    """``GEO``, ``IGSO`` or ``MEO`` of a BeiDou satellite id by its PRN (the slots of the BDS ICDs)."""
    prn = int(sat[1:])
    return "GEO" if prn in _BDS_GEO else ("IGSO" if prn in _BDS_IGSO else "MEO")


def _pierce_point_sc(
    lat_rad: float, lon_rad: float, el_rad: FloatArray, az_rad: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Klobuchar's ionospheric pierce point (latitude, longitude in semicircles) and obliquity factor."""
    e_sc = np.maximum(el_rad, 0.0) / math.pi
    psi = 0.0137 / (e_sc + 0.11) - 0.022
    phi = np.clip(lat_rad / math.pi + psi * np.cos(az_rad), -0.416, 0.416)
    lam = lon_rad / math.pi + psi * np.sin(az_rad) / np.cos(phi * math.pi)
    obliquity = 1.0 + 16.0 * (0.53 - e_sc) ** 3
    return phi, lam, obliquity


class IonosphereTruth:
    """True L1 ionospheric delay: Klobuchar of the broadcast coefficients, scaled, with travelling structure.

    ``I_true = F(el) r I_kb,v(ipp, t) (1 + g . (x_ipp - x_rx) / 10 deg + sum_i a_i sin(k_i . x_ipp - w_i t +
    phi_i))`` with ``F`` the obliquity factor, ``r`` the per-recording ratio (see the module docstring), ``g``
    the residual horizontal gradient (``iono_gradient_per_10deg``) and four waves whose amplitudes give the
    structure RMS ``iono_structure_fraction``.
    """

    N_WAVES = 4

    def __init__(self, iono8: npt.ArrayLike, settings: ErrorBudget, rng: np.random.Generator) -> None:
        self.iono8 = np.asarray(iono8, dtype=np.float64)
        self.enabled = settings.iono
        frac = float(rng.uniform(*settings.iono_residual_fraction))
        larger = bool(rng.uniform() < 0.5)
        self.residual_fraction = frac
        """The drawn residual fraction ``f`` of the true delay."""
        self.ratio = 1.0 / (1.0 - frac) if larger else 1.0 / (1.0 + frac)
        """True over broadcast vertical delay ``r``."""
        size = float(rng.uniform(*settings.iono_gradient_per_10deg))
        azimuth = math.radians(settings.iono_gradient_azimuth_sigma_deg) * float(rng.standard_normal())
        azimuth += math.pi * float(rng.uniform() < 0.5)
        self.gradient_per_10deg = (size * math.cos(azimuth), size * math.sin(azimuth))
        """(north, east) residual gradient of the true vertical delay, fraction of it per 10 deg."""
        n = self.N_WAVES
        w_lo, w_hi = settings.iono_structure_wavelength_km
        p_lo, p_hi = settings.iono_structure_period_min
        lam_km = np.exp(rng.uniform(math.log(w_lo), math.log(w_hi), n))
        period_s = 60.0 * np.exp(rng.uniform(math.log(p_lo), math.log(p_hi), n))
        direction = rng.uniform(0.0, 2 * math.pi, n)
        k = 2 * math.pi / lam_km  # rad/km
        self.k_north = k * np.cos(direction)
        self.k_east = k * np.sin(direction)
        self.omega = 2 * math.pi / period_s
        self.phase = rng.uniform(0.0, 2 * math.pi, n)
        weights = rng.uniform(0.5, 1.0, n)
        # sum of n sines of amplitudes a_i has RMS sqrt(sum a_i^2 / 2)
        self.amp = settings.iono_structure_fraction * weights / math.sqrt(float(np.sum(weights**2)) / 2.0)

    def delays_l1_m(
        self, lat_rad: float, lon_rad: float, el_rad: FloatArray, az_rad: FloatArray, tow_s: float
    ) -> tuple[FloatArray, FloatArray]:
        """(true, broadcast Klobuchar) L1 slant delays [m] of satellites at ``el_rad``, ``az_rad`` (S,)."""
        kb = klobuchar_l1_delay_m(self.iono8, lat_rad, lon_rad, el_rad, az_rad, tow_s)
        if not self.enabled:
            return kb, kb
        phi, lam, _ = _pierce_point_sc(lat_rad, lon_rad, el_rad, az_rad)
        north_km = phi * math.pi * _EARTH_RADIUS_KM
        east_km = lam * math.pi * _EARTH_RADIUS_KM * math.cos(lat_rad)
        arg = (
            north_km[:, None] * self.k_north[None, :]
            + east_km[:, None] * self.k_east[None, :]
            - self.omega[None, :] * tow_s
            + self.phase[None, :]
        )
        structure = np.sin(arg) @ self.amp
        g_n, g_e = self.gradient_per_10deg
        d_lat_deg = np.degrees((phi - lat_rad / math.pi) * math.pi)
        d_lon_deg = np.degrees((lam - lon_rad / math.pi) * math.pi) * math.cos(lat_rad)
        structure = structure + (g_n * d_lat_deg + g_e * d_lon_deg) / 10.0
        return np.asarray(kb * self.ratio * np.maximum(1.0 + structure, 0.0)), kb


def tropo_truth_m(
    lat_rad: float, h_m: float, el_rad: FloatArray, settings: ErrorBudget, wet_offset_m: float
) -> FloatArray:
    """True tropospheric slant delay [m]: Saastamoinen zenith delays from the scene's surface weather, the wet
    one shifted by ``wet_offset_m`` (random walk), mapped with Black and Eisner (1984).

    ``ZHD = 0.0022768 P / (1 - 0.00266 cos 2 lat - 0.00028 h_km)``, ``ZWD = 0.002277 (1255 / T + 0.05) e``
    (``P``, ``e`` in hPa, ``T`` in K; ``e`` from the humidity by RTKLIB's saturation formula).
    """
    el = np.asarray(el_rad, dtype=np.float64)
    if not settings.tropo:
        return saastamoinen_delay_m(lat_rad, h_m, el, 0.7)
    hgt = min(max(h_m, 0.0), 1e4)
    temp = settings.weather_temperature_c + 273.16
    e = 6.108 * settings.weather_humidity * math.exp((17.15 * temp - 4684.0) / (temp - 38.45))
    zhd = (
        0.0022768
        * settings.weather_pressure_hpa
        / (1.0 - 0.00266 * math.cos(2.0 * lat_rad) - 0.00028 * hgt / 1e3)
    )
    zwd = max(0.002277 * (1255.0 / temp + 0.05) * e + wet_offset_m, 0.0)
    s = np.sin(np.maximum(el, 0.0))
    mapping = 1.001 / np.sqrt(0.002001 + s * s)
    return np.asarray(np.where(el > 0.0, (zhd + zwd) * mapping, 0.0))


class SisreModel:
    """Broadcast orbit and clock error projected on the line of sight, per satellite (S satellites).

    ``e(t) = sigma (sqrt(c) n_0 + sqrt(2 (1 - c)) sin(2 pi t / T + phi))`` with ``sigma`` the satellite's
    constellation (and, for BeiDou, orbit type) SISRE RMS, ``c`` the constant share, ``n_0 ~ N(0, 1)``.
    """

    def __init__(self, sats: npt.NDArray[np.str_], settings: ErrorBudget, rng: np.random.Generator) -> None:
        self.sats = np.asarray(sats, dtype="<U3")
        n = self.sats.shape[0]
        by_kind = {
            "G": settings.sisre_gps_m,
            "E": settings.sisre_galileo_m,
            "CMEO": settings.sisre_bds_meo_m,
            "CIGSO": settings.sisre_bds_igso_m,
            "CGEO": settings.sisre_bds_geo_m,
        }
        sigma = np.array(
            [by_kind.get(s[0] + (bds_orbit_kind(s) if s[0] == "C" else ""), 1.0) for s in self.sats]
        )
        self.sigma_m = sigma if settings.ephemeris else np.zeros(n)
        """(S,) SISRE RMS of each satellite [m]."""
        c = settings.sisre_constant_share
        self.const_m = self.sigma_m * math.sqrt(c) * rng.standard_normal(n)
        self.amp_m = self.sigma_m * math.sqrt(2.0 * (1.0 - c))
        h_lo, h_hi = settings.sisre_period_h
        self.omega = np.asarray(2 * math.pi / (3600.0 * rng.uniform(h_lo, h_hi, n)), dtype=np.float64)
        self.phase = np.asarray(rng.uniform(0.0, 2 * math.pi, n), dtype=np.float64)
        self.index = {str(s): i for i, s in enumerate(self.sats)}

    def error_m(self, sats: npt.NDArray[np.str_], tow_s: float) -> tuple[FloatArray, FloatArray]:
        """(range error [m], its rate [m/s]) of satellites ``sats`` at GPST ``tow_s``."""
        i = np.array([self.index[str(s)] for s in sats], dtype=np.int64)
        arg = self.omega[i] * tow_s + self.phase[i]
        err = self.const_m[i] + self.amp_m[i] * np.sin(arg)
        rate = self.amp_m[i] * self.omega[i] * np.cos(arg)
        return np.asarray(err), np.asarray(rate)


def knife_edge_loss_db(nu: npt.ArrayLike) -> FloatArray:
    """Single knife-edge diffraction loss ``J(nu)`` [dB], ITU-R P.526-15 eq. (31); 0 for ``nu <= -0.78``.

    ``J(nu) = 6.9 + 20 log10(sqrt((nu - 0.1)^2 + 1) + nu - 0.1)`` (6 dB at grazing, ``nu = 0``).
    """
    v = np.asarray(nu, dtype=np.float64)
    j = 6.9 + 20.0 * np.log10(np.sqrt((v - 0.1) ** 2 + 1.0) + v - 0.1)
    return np.asarray(np.where(v > -0.78, np.maximum(j, 0.0), 0.0))


@dataclass(frozen=True)
class CalibrationErrors:
    """True minus calibrated sensor parameters of one recording."""

    camera_focal_scale: float
    """True focal length over the calibrated one."""
    camera_principal_point_px: tuple[float, float]
    """True minus calibrated principal point (x, y) at the 2048 px reference height [px]."""
    camera_rotation_deg: float
    """True minus calibrated camera rotation about its axis [deg]."""
    lidar_yaw_deg: float
    """True minus calibrated LiDAR yaw [deg]."""
    lidar_offset_m: tuple[float, float, float]
    """True minus calibrated LiDAR position in the body frame [m]."""


def draw_calibration(settings: ErrorBudget, rng: np.random.Generator) -> CalibrationErrors:
    """The calibration errors of one recording (all zero when ``settings.calibration`` is off)."""
    z = rng.standard_normal(8)
    if not settings.calibration:
        return CalibrationErrors(1.0, (0.0, 0.0), 0.0, 0.0, (0.0, 0.0, 0.0))
    pp = settings.camera_principal_point_error_px
    lo = settings.lidar_offset_error_m
    return CalibrationErrors(
        camera_focal_scale=1.0 + settings.camera_focal_error * float(z[0]),
        camera_principal_point_px=(pp * float(z[1]), pp * float(z[2])),
        camera_rotation_deg=settings.camera_rotation_error_deg * float(z[3]),
        lidar_yaw_deg=settings.lidar_yaw_error_deg * float(z[4]),
        lidar_offset_m=(lo * float(z[5]), lo * float(z[6]), lo * float(z[7])),
    )
