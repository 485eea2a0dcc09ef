"""``window`` in the experiments pipeline: the sensors it is fed, its reduced modes and what it reports."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from skyfactor.errors import ConfigError, InputFileError
from skyfactor.estimation.solution import Estimator
from skyfactor.estimation.window import solve_window
from skyfactor.experiments.datasets import load_dataset
from skyfactor.experiments.pipeline import (
    DEFAULT_METHODS,
    PipelineSettings,
    RunResult,
    heading_sigma_deg,
    parse_methods,
    run_dataset,
    window_inputs,
    window_settings,
)
from skyfactor.experiments.results.folder import write_result_folder
from skyfactor.perception.classes import Visibility, VisibilityMethod
from skyfactor.perception.heading import HeadingSearchSettings

from ..bagtools import short_obs, write_hk_toml

EPOCHS = 10


def _simulate(out: Path, sensors: bool) -> Path:
    from skyfactor.experiments.simulation import load_scene, simulate

    scene = load_scene("canyon-irregular")
    scene = replace(
        scene,
        camera=replace(scene.camera, size_px=128),
        lidar=replace(scene.lidar, azimuth_resolution_deg=1.0),
    )
    simulate(scene, out, epochs=EPOCHS, seed=7, sensors=sensors)
    return out / "dataset.toml"


@pytest.fixture(scope="module")
def canyon(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short simulated canyon drive with camera, LiDAR and AHRS; its dataset.toml."""
    return _simulate(tmp_path_factory.mktemp("canyon"), sensors=True)


@pytest.fixture(scope="module")
def canyon_gnss(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same drive as a GNSS-only recording (no [sensors])."""
    return _simulate(tmp_path_factory.mktemp("canyon_gnss"), sensors=False)


def _run(toml: Path, methods: str = "wls,window") -> RunResult:
    settings = PipelineSettings(
        methods=parse_methods(methods), visibility_method=VisibilityMethod.PAPER, progress=False
    )
    return run_dataset(load_dataset(toml), settings)


def _direct(run: RunResult, with_inputs: bool) -> np.ndarray:
    """Positions of ``solve_window`` called directly with (or without) the pipeline's inputs."""
    heading, pin = window_inputs(run.table, run.perception) if with_inputs else (None, None)
    ws = window_settings(run.settings, run.wls_settings)
    sol = solve_window(
        run.table, run.nav.iono_gps, ws, iono_bds=run.nav.iono_bds, heading=heading, perception=pin
    )
    return sol.p_ecef_m


def test_window_with_camera_lidar_and_heading(canyon: Path, tmp_path: Path) -> None:
    run = _run(canyon)  # no wls-nc / fg-nc asked for: the LiDAR must still run for the window
    w = run.results["window"]
    assert w.applicable and w.reason == ""
    sol = w.solution
    assert sol.n_epochs == run.table.n_epochs == EPOCHS
    assert sol.ok.all() and run.metrics["methods"]["window"]["availability"] == 1.0

    p = run.perception
    assert p.heading_rad is not None and p.heading_sigma_rad is not None
    assert np.isfinite(p.heading_rad).all()  # the AHRS runs at 100 Hz: every epoch has a heading
    # the AHRS sigma (noise and bias allowance), or the refined heading's where the camera + C/N0 found the bias
    ahrs_sigma = math.radians(math.hypot(0.5, 3.0))
    refined = np.isclose(p.heading_sigma_rad, HeadingSearchSettings().sigma_rad)
    assert np.all(refined | np.isclose(p.heading_sigma_rad, ahrs_sigma))
    assert ("refined by the camera" in p.heading_note) == bool(refined.any())
    corrected = (p.cls == Visibility.NLOS) & np.isfinite(p.reflection_delay_m)
    assert p.camera and p.lidar and corrected.any()

    heading, pin = window_inputs(run.table, p)
    assert heading is not None and pin is not None
    np.testing.assert_array_equal(heading.heading_rad, p.heading_rad)
    assert pin.cls is p.cls and pin.reflection_delay_m is p.reflection_delay_m
    assert pin.delay_spread_m is p.delay_spread_m  # the s_d of the NLOS noise model
    # the pipeline hands exactly these inputs to the estimator, and they change the answer
    np.testing.assert_array_equal(sol.p_ecef_m, _direct(run, with_inputs=True))
    assert np.max(np.abs(sol.p_ecef_m - _direct(run, with_inputs=False))) > 0.01

    n_nlos = int(np.sum(p.in_view & (p.cls == Visibility.NLOS)))
    assert w.note.startswith("with sensors: pseudorange + Doppler + motion; heading factor on ")
    assert "sigma 3.04 deg = [imu] heading_noise_deg 0.5 (+) bias allowance 3" in w.note
    assert f"camera: {n_nlos} NLOS records, {int(corrected.sum())} corrected by LiDAR delays" in w.note

    write_result_folder(run, tmp_path / "out", plots=False)
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["methods"]["window"]["note"] == w.note and "note" not in m["methods"]["wls"]
    with (tmp_path / "out" / "epochs.csv").open(newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["method"] == "window"]
    assert [r["status"] for r in rows] == list(sol.status) and len(rows) == EPOCHS
    cfg = json.loads((tmp_path / "out" / "config.json").read_text())
    assert cfg["pipeline"]["window"]["kernel"] == "cauchy"
    assert cfg["dataset"]["imu"]["heading_noise_deg"] == 0.5  # from the dataset loader, as the sigma used it
    assert cfg["pipeline"]["window"]["wls"]["weighting"]["type"] == "Cn0ElevationWeighting"


def test_window_without_lidar_runs_reduced(canyon: Path) -> None:
    toml = canyon.with_name("no_lidar.toml")
    toml.write_text(canyon.read_text().replace('points = "/velodyne_points"', 'points = "/no/such/topic"'))
    run = _run(toml)
    w = run.results["window"]
    assert w.applicable and w.solution.ok.all()
    assert not run.perception.lidar and not np.isfinite(run.perception.reflection_delay_m).any()
    assert (
        ", 0 corrected by LiDAR delays, " in w.note and "(no LiDAR: no LiDAR scan (/no/such/topic)" in w.note
    )


def test_window_gnss_only_dataset(canyon_gnss: Path) -> None:
    run = _run(canyon_gnss)
    w = run.results["window"]
    assert w.applicable and w.solution.n_epochs == EPOCHS and w.solution.ok.all()
    assert w.note == (
        "GNSS only: pseudorange + Doppler + motion; no AHRS heading: the dataset has no [sensors] (GNSS only); "
        "no camera: the dataset has no [sensors] (GNSS only)"
    )
    assert run.perception.heading_rad is not None and np.isnan(run.perception.heading_rad).all()
    assert window_inputs(run.table, run.perception) == (None, None)
    np.testing.assert_array_equal(w.solution.p_ecef_m, _direct(run, with_inputs=False))
    assert run.metrics["methods"]["window"]["note"] == w.note


def test_heading_sigma(canyon: Path, canyon_gnss: Path) -> None:
    sigma, how = heading_sigma_deg(load_dataset(canyon))
    assert sigma == pytest.approx(math.hypot(0.5, 3.0)) and "[imu] heading_noise_deg 0.5" in how
    sigma, how = heading_sigma_deg(load_dataset(canyon_gnss), PipelineSettings(heading_noise_default_deg=4.0))
    assert sigma == pytest.approx(5.0) and "default noise 4 (no [imu] heading_noise_deg)" in how
    bad = canyon_gnss.with_name("bad_imu.toml")
    bad.write_text(canyon_gnss.read_text() + '\n[imu]\nheading_noise_deg = "small"\n')
    with pytest.raises(  # the dataset loader checks the value (the pipeline reads no TOML of its own)
        InputFileError,
        match=r"bad_imu.toml:\d+: \[imu\] heading_noise_deg: must be a finite number in \[0, 180\]",
    ):
        load_dataset(bad)
    assert (
        load_dataset(canyon).imu.heading_noise_deg == 0.5
        and load_dataset(canyon_gnss).imu.heading_noise_deg is None
    )
    with pytest.raises(ConfigError, match="heading_bias_allowance_deg must be a finite number >= 0"):
        PipelineSettings(heading_bias_allowance_deg=-1.0)
    with pytest.raises(ConfigError, match="both 0"):
        PipelineSettings(heading_noise_default_deg=0.0, heading_bias_allowance_deg=0.0)


def test_window_is_opt_in_except_in_the_demo() -> None:
    from skyfactor.experiments.demo import demo_methods

    assert Estimator.WINDOW not in DEFAULT_METHODS
    assert demo_methods() == (*DEFAULT_METHODS, Estimator.WINDOW, Estimator.INS)


def test_hk_window_matches_spp(tmp_path: Path, hk_dir: Path) -> None:
    """GNSS-only HK 2019: the pipeline's window is ``skyfactor spp --estimator window --weighting cn0-elevation``."""
    from skyfactor.estimation.wls import WlsSettings
    from skyfactor.experiments.spp import run_spp
    from skyfactor.gnss.weighting import Cn0ElevationWeighting

    d = hk_dir
    obs = short_obs(d / "COM3_190428_124409.obs", tmp_path / "short.obs", 46701.0, 60)
    run = _run(write_hk_toml(tmp_path, obs), "window")
    w = run.results["window"]
    assert w.note.startswith("GNSS only: ")
    ws = WlsSettings(systems=("G", "C"), weighting=Cn0ElevationWeighting())
    spp = run_spp(obs, [d / "hksc1180.19n", d / "hksc1180.19b"], ws, estimator=Estimator.WINDOW)
    assert spp.solution.n_epochs == w.solution.n_epochs == 60
    np.testing.assert_array_equal(w.solution.status, spp.solution.status)
    np.testing.assert_array_equal(w.solution.p_ecef_m, spp.solution.p_ecef_m)


def test_fg_nc_and_window_compose_the_nlos_noise_alike(canyon: Path) -> None:
    """One composition (``estimation.nlos.corrected_nlos``) for fg-nc and window: same records corrected, same
    offsets, same inflation from the same ordinary variance; fg-nc no longer refuses a NaN confidence and now
    follows ``PipelineSettings.nlos_noise``."""
    from skyfactor.estimation.nlos import corrected_nlos
    from skyfactor.experiments.pipeline import nlos_correction
    from skyfactor.factors.noise import NlosNoiseSettings

    run = _run(canyon)  # window asked for: the LiDAR delays are estimated
    p, ref = run.perception, run.results["wls"].solution
    fg = nlos_correction(Estimator.FG_NC, p, run.settings, ref)
    assert fg.corrected.any()
    win = corrected_nlos(p.cls, p.confidence, p.reflection_delay_m, p.delay_spread_m, ref.var_m2, uncorrected="exclude",
                         noise=window_settings(run.settings, run.wls_settings).nlos_noise)  # fmt: skip
    np.testing.assert_array_equal(fg.corrected, win.corrected)
    np.testing.assert_array_equal(fg.pr_offset_m, win.pr_offset_m)
    np.testing.assert_array_equal(fg.var_m2[fg.corrected], win.var_m2[win.corrected])
    np.testing.assert_allclose((ref.var_m2 + fg.var_extra_m2)[fg.corrected], win.var_m2[fg.corrected])
    # a NaN confidence (no camera call to trust) is the minimum confidence, not an error
    k = int(np.flatnonzero(fg.corrected)[0])
    conf = p.confidence.copy()
    conf[k] = np.nan
    nan_fg = nlos_correction(Estimator.FG_NC, replace(p, confidence=conf), run.settings, ref)
    assert np.isfinite(nan_fg.var_m2[k]) and nan_fg.var_m2[k] > fg.var_m2[k]
    # the pipeline's noise settings reach fg-nc and window alike
    loose = replace(run.settings, nlos_noise=NlosNoiseSettings(sigma_correction_m=10.0))
    assert np.all(
        nlos_correction(Estimator.FG_NC, p, loose, ref).var_m2[fg.corrected] > fg.var_m2[fg.corrected]
    )
    own = PipelineSettings(nlos_noise=NlosNoiseSettings(sigma_correction_m=10.0))  # window settings not given
    assert window_settings(own, run.wls_settings).nlos_noise.sigma_correction_m == 10.0
