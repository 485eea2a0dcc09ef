"""The error budget: each term against its formula or literature value, its switch, and its settings' checks."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.experiments.simulation.budget import (
    IonosphereTruth,
    SisreModel,
    bds_orbit_kind,
    draw_calibration,
    knife_edge_loss_db,
    tropo_truth_m,
)
from skyfactor.experiments.simulation.render import camera_from_settings, true_camera
from skyfactor.experiments.simulation.scene import CameraSettings, ErrorBudget, parse_scene
from skyfactor.experiments.simulation.signals import CHIP_CA_M, code_multipath_error_m
from skyfactor.gnss.atmosphere import KLOBUCHAR_DEFAULT, saastamoinen_delay_m

LAT, LON = math.radians(22.3), math.radians(114.17)


def _sky(n: int = 400, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return np.radians(rng.uniform(15.0, 90.0, n)), np.radians(rng.uniform(0.0, 360.0, n))


def test_knife_edge_loss_matches_itu_r_p526() -> None:
    # ITU-R P.526-15 eq. (31): 6 dB at grazing, about 13.9 dB at nu = 1, nothing below nu = -0.78
    j = knife_edge_loss_db([-1.0, -0.78, 0.0, 1.0, 2.4])
    assert j[0] == 0.0 and j[1] == 0.0
    assert j[2] == pytest.approx(6.03, abs=0.01)
    assert j[3] == pytest.approx(13.93, abs=0.01)
    assert np.all(np.diff(j) >= 0.0)


@pytest.mark.parametrize("fraction", [0.4, 0.5, 0.6])
def test_iono_residual_is_the_drawn_fraction_of_the_true_delay(fraction: float) -> None:
    """Without structure or gradient the receiver's Klobuchar leaves exactly ``f`` of the true delay."""
    settings = ErrorBudget(
        iono_residual_fraction=(fraction, fraction),
        iono_structure_fraction=0.0,
        iono_gradient_per_10deg=(0, 0),
    )
    el, az = _sky()
    for seed in range(6):  # both signs of the ratio
        truth = IonosphereTruth(KLOBUCHAR_DEFAULT, settings, np.random.default_rng(seed))
        true, kb = truth.delays_l1_m(LAT, LON, el, az, 300000.0)
        np.testing.assert_allclose(np.abs(true - kb) / true, fraction, rtol=1e-9)


def test_iono_default_residual_is_40_to_60_percent_rms() -> None:
    el, az = _sky()
    fractions = []
    for seed in range(20):
        truth = IonosphereTruth(KLOBUCHAR_DEFAULT, ErrorBudget(), np.random.default_rng(seed))
        true, kb = truth.delays_l1_m(LAT, LON, el, az, 300000.0)
        fractions.append(float(np.sqrt(np.mean((true - kb) ** 2) / np.mean(true**2))))
    assert 0.4 <= float(np.median(fractions)) <= 0.65
    off = IonosphereTruth(KLOBUCHAR_DEFAULT, ErrorBudget(iono=False), np.random.default_rng(0))
    true, kb = off.delays_l1_m(LAT, LON, el, az, 300000.0)
    np.testing.assert_array_equal(true, kb)


def test_iono_gradient_makes_north_and_south_differ() -> None:
    """A residual gradient: north and south satellites at the same elevation get different residuals."""
    settings = ErrorBudget(
        iono_residual_fraction=(0.5, 0.5),
        iono_structure_fraction=0.0,
        iono_gradient_per_10deg=(0.4, 0.4),
        iono_gradient_azimuth_sigma_deg=0.0,
    )
    truth = IonosphereTruth(KLOBUCHAR_DEFAULT, settings, np.random.default_rng(3))
    el = np.radians([20.0, 20.0])
    true, kb = truth.delays_l1_m(LAT, LON, el, np.radians([0.0, 180.0]), 300000.0)
    ratio = true / kb
    assert abs(ratio[0] - ratio[1]) > 0.4 * truth.ratio  # +-0.4 per 10 deg over +-7 deg of pierce point


def test_tropo_truth_with_the_receivers_weather_differs_only_by_the_mapping() -> None:
    h = 5.0
    pres = 1013.25 * (1.0 - 2.2557e-5 * h) ** 5.2568
    std = ErrorBudget(
        weather_pressure_hpa=pres, weather_temperature_c=15.0 - 6.5e-3 * h, weather_humidity=0.7
    )
    el = np.radians([15.0, 30.0, 60.0, 90.0])
    rx = saastamoinen_delay_m(LAT, h, el, 0.7)
    truth = tropo_truth_m(LAT, h, el, std, 0.0)
    np.testing.assert_allclose(truth, rx, rtol=0.015)  # Black-Eisner against 1 / sin(el)
    humid = tropo_truth_m(LAT, h, el, ErrorBudget(weather_temperature_c=30.0, weather_humidity=0.85), 0.0)
    zenith_excess = humid[-1] - rx[-1]
    assert 0.15 < zenith_excess < 0.35  # a tropical day's wet delay against the standard atmosphere
    off = tropo_truth_m(LAT, h, el, ErrorBudget(tropo=False), 0.0)
    np.testing.assert_allclose(off, rx, rtol=1e-12)


def test_sisre_rms_per_constellation_and_slow() -> None:
    sats = np.array(
        [f"G{i:02d}" for i in range(1, 33)] * 20 + [f"C{i:02d}" for i in (1, 2, 3, 4, 5)] * 80, dtype="<U3"
    )
    unique = np.array([f"{s}{k}" for k, s in enumerate(sats)])  # 1,040 independent satellites
    model = SisreModel(np.array([s[:3] for s in unique]), ErrorBudget(), np.random.default_rng(7))
    # one draw per satellite id: the model's arrays are per id; sample many ids by re-drawing
    rms = {}
    for prefix, sigma in (("G", 0.6), ("C", 1.8)):
        draws = []
        for seed in range(40):
            m = SisreModel(np.array(sorted({str(s) for s in sats if s[0] == prefix})), ErrorBudget(),
                           np.random.default_rng(seed))  # fmt: skip
            e, _ = m.error_m(m.sats, 300000.0)
            draws.append(e)
        rms[prefix] = float(np.sqrt(np.mean(np.concatenate(draws) ** 2)))
        assert rms[prefix] == pytest.approx(sigma, rel=0.2)
    e0, rate = model.error_m(model.sats[:10], 300000.0)
    e1, _ = model.error_m(model.sats[:10], 300060.0)
    assert np.max(np.abs(e1 - e0)) < 0.05  # slowly varying
    np.testing.assert_allclose(e1 - e0, 60.0 * rate, atol=2e-3)
    assert (
        bds_orbit_kind("C03") == "GEO" and bds_orbit_kind("C13") == "IGSO" and bds_orbit_kind("C30") == "MEO"
    )
    zero = SisreModel(model.sats[:5], ErrorBudget(ephemeris=False), np.random.default_rng(0))
    assert np.all(zero.error_m(zero.sats, 1.0)[0] == 0.0)


def test_code_multipath_envelope() -> None:
    lam = 0.19
    d = 0.2
    # beyond 1 + d/2 chips a reflection does not bias the DLL
    assert code_multipath_error_m(0.5, CHIP_CA_M * 1.11, lam, CHIP_CA_M, d) == 0.0
    # short delays: at most alpha / (1 - alpha) of the delay; in phase exactly alpha / (1 + alpha) of it
    delay = 10 * lam
    assert code_multipath_error_m(0.5, delay, lam, CHIP_CA_M, d) == pytest.approx(delay / 3.0)
    delays = np.linspace(1.0, 300.0, 3000)
    err = code_multipath_error_m(0.5, delays, lam, CHIP_CA_M, d)
    assert np.max(np.abs(err)) <= d * CHIP_CA_M / 2.0 + 1e-9
    assert np.max(err) > 0.3 * d * CHIP_CA_M / 2.0 and np.min(err) < -0.3 * d * CHIP_CA_M / 2.0


def test_calibration_errors_change_the_rendered_camera_only_when_on() -> None:
    cam = camera_from_settings(CameraSettings(size_px=512))
    cal = draw_calibration(ErrorBudget(), np.random.default_rng(5))
    assert cal.camera_focal_scale != 1.0 and cal.lidar_yaw_deg != 0.0
    true = true_camera(cam, cal)
    assert true.f_px == pytest.approx(cam.f_px * cal.camera_focal_scale)  # type: ignore[attr-defined]
    assert true.cx == pytest.approx(cam.cx + cal.camera_principal_point_px[0] * 512 / 2048)  # type: ignore[attr-defined]
    off = draw_calibration(ErrorBudget(calibration=False), np.random.default_rng(5))
    assert off.camera_focal_scale == 1.0 and off.lidar_offset_m == (0.0, 0.0, 0.0)
    assert true_camera(cam, off) == cam


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"errors": {"weather_humidity": 1.5}}, r"\[errors\] weather_humidity must be within 0..1, got 1.5"),
        ({"errors": {"iono_residual_fraction": [0.6, 0.4]}}, r"\[errors\] iono_residual_fraction"),
        ({"errors": {"sisre_gps_m": -1.0}}, r"\[errors\] sisre_gps_m must be a finite number >= 0"),
        ({"errors": {"iono": 1}}, r"\[errors\] iono must be true or false"),
        ({"errors": {"ionosphere": True}}, r"\[errors\] has unknown key 'ionosphere'"),
        ({"receiver": {"rate_hz": 0.0}}, r"\[receiver\] rate_hz must be within 0.01..50 Hz"),
        ({"receiver": {"stamp_offset_s": [-0.6, 0.0]}}, r"\[receiver\] stamp_offset_s must be"),
        ({"receiver": {"late_epoch_probability": 2.0}}, r"\[receiver\] late_epoch_probability"),
    ],
)
def test_bad_budget_settings_are_named(table: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_scene({"scene": {"name": "x"}, **table}, "test.toml")
