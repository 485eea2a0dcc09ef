"""Rendered frames with true sky masks, and the ``rendered`` sky model scored on a seed it was not fitted on."""

from __future__ import annotations

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.experiments.simulation import load_scene
from skyfactor.experiments.simulation.render import camera_from_settings
from skyfactor.experiments.simulation.sky_pairs import sky_pairs
from skyfactor.perception.sky import FisheyeCircle, segment_sky, sky_iou, sky_settings_for


@pytest.mark.parametrize("name", ["canyon-regular", "canyon-irregular"])
def test_rendered_model_segments_unseen_layouts(name: str) -> None:
    scene = load_scene(name)
    cam = camera_from_settings(scene.camera)
    circle = FisheyeCircle(*cam.principal_point, cam.horizon_radius_px())
    ious, urban = [], []
    for pair in sky_pairs(scene, seed=4242, frames=3, duration_s=120.0):
        assert pair.image_bgr.shape == (*pair.sky_mask.shape, 3)
        sky = pair.sky_mask > 127
        assert 0.02 < sky[circle.mask(*sky.shape)].mean() < 0.8  # a canyon: some sky, mostly buildings
        assert not sky[~cam_valid(cam, sky.shape)].any()  # no sky outside the field of view
        ious.append(
            sky_iou(
                segment_sky(pair.image_bgr, sky_settings_for("rendered"), circle).mask, pair.sky_mask, circle
            )
        )
        urban.append(
            sky_iou(
                segment_sky(pair.image_bgr, sky_settings_for("urban"), circle).mask, pair.sky_mask, circle
            )
        )
    assert np.mean(ious) >= 0.88, ious
    assert np.mean(urban) < np.mean(ious)


def cam_valid(cam, shape) -> np.ndarray:  # type: ignore[no-untyped-def]
    h, w = shape
    xs, ys = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    _, ok = cam.unproject(np.stack([xs.ravel(), ys.ravel()], axis=1))
    return np.asarray(ok).reshape(h, w)


def test_unknown_sky_model_is_named() -> None:
    with pytest.raises(ConfigError, match=r"unknown sky model 'indoor'; known: (.*, )?rendered, urban"):
        sky_settings_for("indoor")
