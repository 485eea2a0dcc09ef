"""Signal physics: the analytic single-facade delay, open sky, Doppler against the range derivative."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from skyfactor.experiments.simulation import Simulator, load_scene, signal_stats
from skyfactor.experiments.simulation.scene import ErrorBudget, Scene
from skyfactor.experiments.simulation.signals import SignalClass, specular_reflections
from skyfactor.experiments.simulation.world import StreetAxis, build_world


@pytest.fixture(scope="module")
def wall_world(make_wall_scene):  # type: ignore[no-untyped-def]
    scene = make_wall_scene()
    return build_world(scene, StreetAxis(0.0, 0.0, 400.0, -10.0, 100.0), 50.0, np.random.default_rng(0))


@pytest.mark.parametrize(("el_deg", "az_deg"), [(30.0, 270.0), (45.0, 240.0), (20.0, 300.0), (60.0, 200.0)])
def test_single_facade_delay_is_2d_cos_el_cos_psi(wall_world, unit_enu, el_deg: float, az_deg: float) -> None:  # type: ignore[no-untyped-def]
    p = np.array([0.0, 0.0, 1.9])
    ref = specular_reflections(wall_world, p, unit_enu(el_deg, az_deg)[None, :], None, 150.0)
    assert ref.facade[0] >= 0
    psi = math.radians(az_deg - 270.0)  # the facade normal points west (azimuth 270 deg)
    expected = 2.0 * 10.0 * math.cos(math.radians(el_deg)) * math.cos(psi)
    assert ref.extra_m[0] == pytest.approx(expected, abs=1e-9)
    q = ref.point_m[0]
    assert q[0] == pytest.approx(10.0, abs=1e-9)  # the reflection point is on the facade plane
    assert 0.0 < q[2] < 60.0
    assert wall_world.facades.ids[ref.facade[0]].startswith("B000F")


def test_no_reflection_above_the_roof_or_from_behind(wall_world, unit_enu) -> None:  # type: ignore[no-untyped-def]
    p = np.array([0.0, 0.0, 1.9])
    dirs = np.stack(
        [unit_enu(86.0, 270.0), unit_enu(30.0, 90.0)]
    )  # reflection point above 60 m; satellite behind
    ref = specular_reflections(wall_world, p, dirs, None, 150.0)
    assert np.all(ref.facade == -1)
    assert np.all(ref.extra_m == 0.0)


def test_blocked_leg_invalidates_the_reflection(make_wall_scene, unit_enu) -> None:  # type: ignore[no-untyped-def]
    scene = make_wall_scene()
    from dataclasses import replace

    from skyfactor.experiments.simulation.scene import BuildingSpec

    blocker = BuildingSpec(((-40.0, -400.0), (-20.0, -400.0), (-20.0, 400.0), (-40.0, 400.0)), 200.0)
    scene = replace(scene, buildings=(*scene.buildings, blocker))
    world = build_world(scene, StreetAxis(0.0, 0.0, 400.0, -10.0, 100.0), 50.0, np.random.default_rng(0))
    ref = specular_reflections(world, np.array([0.0, 0.0, 1.9]), unit_enu(30.0, 270.0)[None, :], None, 150.0)
    assert ref.facade[0] == -1  # the leg from the east wall towards the western satellite hits the blocker


def _open_sky_wls_2d_m(
    tmp_path: Path, scene: Scene, seed: int, epochs: int
) -> tuple[np.ndarray, dict[str, float]]:
    from skyfactor.estimation.wls import WlsSettings
    from skyfactor.experiments.simulation.recording import write_gnss_files
    from skyfactor.experiments.spp import run_spp
    from skyfactor.gnss.frames import ecef_to_enu

    sim = Simulator(scene, epochs, seed=seed)
    rec = sim.run_gnss()
    files = write_gnss_files(sim, rec, tmp_path)
    sol = run_spp(files["obs"], [files["nav"]], WlsSettings(systems=("G", "C")))
    truth = sim.model.enu_to_ecef(sim.trajectory.at(rec.t_rel_s - rec.clock_bias_s).p_enu_m)
    enu = np.array([ecef_to_enu(p, t) for p, t in zip(sol.solution.p_ecef_m, truth, strict=True)])
    return np.hypot(enu[:, 0], enu[:, 1]), signal_stats(rec)


def test_open_sky_error_comes_from_the_budget(tmp_path: Path, open_sky_scene: Scene) -> None:
    """Open sky: no NLOS; WLS (RTKLIB weighting) is off by a real receiver's 0.7-4 m with the error budget
    and at the noise level (< 1 m) with every error source of the budget switched off."""
    off = ErrorBudget(
        iono=False, tropo=False, ephemeris=False, multipath=False, nlos_tracking=False, diffraction=False
    )
    err_on, stats = _open_sky_wls_2d_m(tmp_path / "on", open_sky_scene, 11, 40)
    err_off, _ = _open_sky_wls_2d_m(tmp_path / "off", replace(open_sky_scene, errors=off), 11, 40)
    assert stats["nlos_mean"] == 0.0
    assert stats["los_mean"] >= 12
    assert np.all(np.isfinite(err_on)) and np.all(np.isfinite(err_off))
    rms_on = float(np.sqrt(np.mean(err_on**2)))
    assert 0.7 < rms_on < 4.0
    assert float(np.mean(err_off)) < 1.0
    assert rms_on > 1.5 * float(np.sqrt(np.mean(err_off**2)))


def test_doppler_rate_matches_the_range_derivative() -> None:
    sim = Simulator(load_scene("canyon-regular"), 30, seed=5)
    week, model = sim.week, sim.model
    n_checked = {int(SignalClass.LOS): 0, int(SignalClass.NLOS): 0}
    h = 0.01
    for t in (12.0, 21.5):
        st = sim.trajectory.at(t)
        p, v = st.p_enu_m[0], st.v_enu_mps[0]
        mid = model.evaluate(week, sim.tow0_s + t, p, v, t)
        plus = model.evaluate(week, sim.tow0_s + t + h, p + v * h, v, t)
        minus = model.evaluate(week, sim.tow0_s + t - h, p - v * h, v, t)
        assert np.array_equal(mid.sat, plus.sat) and np.array_equal(mid.sat, minus.sat)
        same = (
            (mid.cls == plus.cls)
            & (mid.cls == minus.cls)
            & (mid.facade == plus.facade)
            & (mid.facade == minus.facade)
        )
        same &= mid.cls != int(SignalClass.BLOCKED)
        # Doppler follows the carrier, whose ionospheric term has the opposite sign of the code's
        fd = ((plus.range_m - 2 * plus.iono_m) - (minus.range_m - 2 * minus.iono_m)) / (2 * h)
        np.testing.assert_allclose(fd[same], mid.rate_mps[same], atol=0.02)
        for c in n_checked:
            n_checked[c] += int(np.sum(same & (mid.cls == c)))
    assert n_checked[int(SignalClass.LOS)] > 0 and n_checked[int(SignalClass.NLOS)] > 0


def test_written_doppler_is_minus_rate_over_wavelength() -> None:
    from skyfactor.experiments.simulation.signals import carrier_hz
    from skyfactor.gnss.constants import C_MPS

    sim = Simulator(load_scene("canyon-regular"), 4, seed=2)
    rec = sim.run_gnss(noise=False)
    r = rec.received
    lam = C_MPS / carrier_hz(rec.sat[r])
    np.testing.assert_allclose(rec.doppler_hz[r], -rec.rate_clean_mps[r] / lam, atol=1e-9)
    np.testing.assert_allclose(rec.pr_m[r], rec.pr_clean_m[r], atol=1e-9)
