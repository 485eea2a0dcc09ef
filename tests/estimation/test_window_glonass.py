"""GLONASS in the estimators: FDMA wavelengths for Doppler, its own clock state, on the static Nagoya receiver."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from skyfactor.estimation.velocity import VelocitySettings, solve_doppler_velocity
from skyfactor.estimation.window import WindowSettings, run_window
from skyfactor.gnss.epoch import MeasurementTable, carrier_frequency_hz, glonass_channels
from skyfactor.gnss.frames import ecef_to_enu, llh_to_ecef
from skyfactor.gnss.navdata import NavData

GRCE = ("G", "R", "C", "E")


def _nagoya(real_data: Callable[..., Path]) -> tuple[NavData, MeasurementTable, np.ndarray]:
    from skyfactor.experiments.spp import load_rinex

    folder = real_data("nagoya_static_20240624_mosaicx5")
    _, nav, table = load_rinex(folder / "rover.obs", [folder / "base.nav"], GRCE)
    lat, lon, h = np.loadtxt(folder / "rover_position.txt")
    return nav, table, np.asarray(llh_to_ecef([np.deg2rad(lat), np.deg2rad(lon), h]))


def test_channels_come_from_the_nav_file_then_the_header(real_data: Callable[..., Path]) -> None:
    nav, table, _ = _nagoya(real_data)
    sat = np.array(["R01", "R10", "R99", "G05"])
    k = glonass_channels(sat, nav, {"R01": 3, "R99": -2})
    # R01 is +1 in base.nav (the header's 3 is overruled, as in RTKLIB's sat2freq), R10 -7 from the nav file,
    # R99 from the header only, a GPS record has none.
    assert k[:3].tolist() == [1.0, -7.0, -2.0]
    assert np.isnan(k[3])
    glo = table.system == "R"
    assert glo.any()
    step = (table.freq_hz[glo] - 1602e6) / 0.5625e6
    np.testing.assert_allclose(step, np.round(step), atol=1e-9)
    assert len(np.unique(np.round(step))) >= 5  # several channels, not all k = 0


def test_glonass_doppler_uses_the_fdma_wavelength(real_data: Callable[..., Path]) -> None:
    _, table, truth = _nagoya(real_data)
    p = np.tile(truth, (table.n_epochs, 1))
    res = solve_doppler_velocity(table, p, VelocitySettings(systems=("R",)))
    speed = np.linalg.norm(res.v_ecef_mps[res.ok], axis=1)
    assert res.ok.mean() > 0.95
    assert np.median(speed) < 0.05  # the receiver is static
    # With every GLONASS channel taken as k = 0 the same Doppler gives a metre per second of false motion.
    t0 = dataclasses.replace(table, freq_hz=carrier_frequency_hz(table.system, table.code))
    res0 = solve_doppler_velocity(t0, p, VelocitySettings(systems=("R",)))
    assert np.median(np.linalg.norm(res0.v_ecef_mps[res0.ok], axis=1)) > 0.5


def test_window_with_glonass_has_its_own_clock_and_keeps_the_accuracy(real_data: Callable[..., Path]) -> None:
    nav, table, truth = _nagoya(real_data)
    ws = dataclasses.replace(WindowSettings().wls, systems=GRCE)
    out = run_window(table, nav.iono_gps, WindowSettings(wls=ws), iono_bds=nav.iono_bds)
    sol = out.solution
    assert sol.ok.all()
    assert sol.systems == GRCE
    clk = sol.clock_m[:, GRCE.index("R")]
    assert np.all(np.isfinite(clk))
    # The GLONASS clock differs from GPS's by an inter-system bias (metres), so a shared clock would be wrong.
    isb_m = clk - sol.clock_m[:, 0]
    assert np.std(isb_m) < 1.0
    enu = ecef_to_enu(sol.p_ecef_m, truth)
    assert np.sqrt(np.mean(np.sum(enu[:, :2] ** 2, axis=1))) < 3.5  # WLS: 3.10 m, RTKLIB G,R,C,E: 3.10 m
    assert np.median(np.linalg.norm(out.v_ecef_mps, axis=1)) < 0.05
