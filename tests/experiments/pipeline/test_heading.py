"""The pipeline's AHRS heading refinement (camera + C/N0) on a simulated canyon drive."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from skyfactor.estimation.wls import WlsSettings, solve_wls
from skyfactor.experiments.datasets import SensorBag, load_dataset, read_truth
from skyfactor.experiments.pipeline import PipelineSettings, camera_aligned_heading, record_el_az
from skyfactor.experiments.spp import load_rinex


def test_refined_heading_beats_the_raw_ahrs(tmp_path: Path) -> None:
    from skyfactor.experiments.simulation import load_scene, simulate

    scene = load_scene("canyon-regular")
    scene = replace(
        scene,
        camera=replace(scene.camera, size_px=256),
        lidar=replace(scene.lidar, azimuth_resolution_deg=4.0),
        errors=replace(scene.errors, calibration=False),  # the camera's mount error would bias the refinement
    )
    simulate(scene, tmp_path, epochs=40, seed=12)
    cfg = load_dataset(tmp_path / "dataset.toml")
    ws = WlsSettings(systems=tuple(cfg.systems))
    _, nav, table = load_rinex(cfg.obs, cfg.nav, ws.systems)
    ref = solve_wls(table, nav.iono_gps, ws, iono_bds=nav.iono_bds)
    p = np.where(np.isfinite(ref.p_ecef_m), ref.p_ecef_m, np.nanmedian(ref.p_ecef_m, axis=0))
    el, az = record_el_az(table, p)
    in_view = table.sv_ok & np.isfinite(el) & (np.nan_to_num(el, nan=-1.0) >= ws.elev_mask_rad)
    with SensorBag(cfg, table.week, table.tow_s) as bag:
        raw = np.asarray(bag.index.heading_rad)
        out = camera_aligned_heading(bag, table, p, cfg, ws, PipelineSettings(), el, az, in_view)
    truth = read_truth(cfg.truth)  # type: ignore[arg-type]
    assert truth.heading_deg is not None
    k = np.searchsorted(truth.tow_s, table.tow_s - 1e-4)  # RINEX keeps the stamps to 0.1 us
    true_h = np.radians(truth.heading_deg[k])

    def err_deg(h: np.ndarray) -> float:
        return float(np.degrees(np.median(np.abs(np.mod(h - true_h + math.pi, 2 * math.pi) - math.pi))))

    assert out.estimated.any()
    assert err_deg(raw) > 1.5  # the simulated AHRS has a bias of a few degrees
    assert err_deg(out.heading_rad) < 0.5 * err_deg(raw)
    assert np.all(out.sigma_rad[out.estimated] < np.radians(1.5))
