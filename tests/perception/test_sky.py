"""Tests of sky segmentation (:mod:`skyfactor.perception.sky`): real-image IoU, drawn images, bad arrays."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

from skyfactor.perception import fisheye_circle, image_io, sky, sky_models
from skyfactor.perception.sky import (
    N_QUADRATIC_WEIGHTS,
    FisheyeCircle,
    SkyImageError,
    SkySettings,
    fit_sky_classifier,
    segment,
    segment_sky,
    segment_sky_paper,
    sky_iou,
    sky_settings_for,
)

CIRCLE_926 = FisheyeCircle.centred(926, 926, 462.0)
CIRCLE_600 = FisheyeCircle.centred(600, 600, 295.0)

RealSet = tuple[list[str], list[np.ndarray], list[np.ndarray]]
DrawnSky = Callable[..., tuple[np.ndarray, np.ndarray]]


def test_real_images_default_iou_and_paper_is_lower(real_sky_set: RealSet) -> None:
    ids, imgs, masks = real_sky_set
    ours = [sky_iou(segment_sky(im).mask, m, CIRCLE_926) for im, m in zip(imgs, masks, strict=True)]
    paper = [sky_iou(segment_sky_paper(im), m, CIRCLE_926) for im, m in zip(imgs, masks, strict=True)]
    assert np.mean(ours) >= 0.90, dict(zip(ids, np.round(ours, 3), strict=True))
    assert min(ours) >= 0.78
    assert 0.3 < np.mean(paper) < np.mean(ours)


@pytest.mark.slow
def test_real_images_leave_a_group_out(real_sky_set: RealSet) -> None:
    """Weights refitted without a block of neighbouring (near-duplicate) frames still reach 0.90 on it."""
    _, imgs, masks = real_sky_set
    groups = [range(0, 5), range(5, 8), range(8, 11)]
    scores = []
    for g in groups:
        train = [k for k in range(len(imgs)) if k not in g]
        w = fit_sky_classifier([imgs[k] for k in train], [masks[k] for k in train], max_samples=60_000)
        st = SkySettings(weights=w)
        scores += [sky_iou(segment_sky(imgs[k], st).mask, masks[k], CIRCLE_926) for k in g]
    assert np.mean(scores) >= 0.90


@pytest.mark.parametrize("work", [128, 256])
def test_drawn_image_is_segmented_nearly_perfectly(drawn_sky: DrawnSky, work: int) -> None:
    img, truth = drawn_sky()
    seg = segment_sky(img, SkySettings(work_size_px=work))
    assert seg.valid
    assert sky_iou(seg.mask, truth, CIRCLE_600) > 0.97
    assert seg.mask.shape == (600, 600) and seg.mask.dtype == np.uint8
    assert set(np.unique(seg.mask)) <= {0, 255}
    # cleanliness is high in open sky, lower at the wall's edge
    wx = seg.to_work([[450.0, 300.0], [180.0, 300.0]])
    cw = seg.confidence_work
    assert cw[int(wx[0, 1]), int(wx[0, 0])] > 0.8
    assert cw[int(wx[1, 1]), int(wx[1, 0])] < cw[int(wx[0, 1]), int(wx[0, 0])]


def test_drawn_image_without_white_border_uses_given_radius(drawn_sky: DrawnSky) -> None:
    img, truth = drawn_sky(white_outside=False)
    seg = segment_sky(img, circle=300.0)
    assert sky_iou(seg.mask, truth, CIRCLE_600) > 0.97


def test_paper_method_on_drawn_image(drawn_sky: DrawnSky) -> None:
    img, truth = drawn_sky()
    m = segment_sky_paper(img)
    assert m.dtype == np.uint8 and m.shape == truth.shape
    assert sky_iou(m, truth, CIRCLE_600) > 0.8


@pytest.mark.parametrize("method", list(sky_models.SkyMethod))
def test_segment_dispatches_to_the_named_method(drawn_sky: DrawnSky, method: sky_models.SkyMethod) -> None:
    img, _ = drawn_sky(200)
    want = {
        sky_models.SkyMethod.PAPER: lambda: segment_sky_paper(img),
        sky_models.SkyMethod.LEARNED: lambda: sky.segment_sky_learned(img).class_mask,
        sky_models.SkyMethod.DEFAULT: lambda: segment_sky(img).mask,
    }[method]()
    np.testing.assert_array_equal(segment(img, method), want)
    np.testing.assert_array_equal(segment(img, method.value), want)


def test_bad_arrays() -> None:
    with pytest.raises(SkyImageError, match="the image is empty"):
        segment_sky(np.zeros((0, 0, 3), np.uint8))
    with pytest.raises(SkyImageError, match=r"expected an H x W x 3 BGR image, got shape \(4, 4, 4, 4\)"):
        segment_sky(np.zeros((4, 4, 4, 4), np.uint8))
    with pytest.raises(SkyImageError, match="too small to segment"):
        segment_sky(np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(SkyImageError, match="the image is empty"):
        segment_sky_paper(np.zeros((0, 5), np.uint8))
    with pytest.raises(SkyImageError, match=r"the fish-eye circle radius 3\.0 px is too small"):
        segment_sky(np.zeros((64, 64, 3), np.uint8), circle=3.0)


def test_mask_shapes_must_agree_for_iou() -> None:
    with pytest.raises(SkyImageError, match=r"mask shapes differ: \(4, 4\) vs \(4, 5\)"):
        sky_iou(np.zeros((4, 4)), np.zeros((4, 5)), FisheyeCircle.centred(4, 4))


def test_all_black_is_flagged_invalid() -> None:
    seg = segment_sky(np.zeros((300, 300, 3), np.uint8))
    assert not seg.valid and seg.reason == "too_dark"
    assert not np.any(seg.mask)


def test_single_channel_is_accepted_with_a_note(drawn_sky: DrawnSky) -> None:
    img, _ = drawn_sky()
    grey = img.mean(axis=2).astype(np.uint8)
    seg = segment_sky(grey)
    assert "greyscale input: no colour cues" in seg.notes
    assert seg.mask.shape == grey.shape


def test_floating_bright_cloud_becomes_sky_but_a_dark_blob_does_not(drawn_sky: DrawnSky) -> None:
    img, truth = drawn_sky()
    yy, xx = np.mgrid[0:600, 0:600]
    cloud = np.hypot(xx - 420, yy - 250) < 40  # grey-white, floating in the sky
    blob = np.hypot(xx - 330, yy - 420) < 25  # dark, floating (a sign, a lamp): stays not-sky
    img[cloud] = (200, 200, 205)
    img[blob] = (60, 60, 70)
    truth = np.where(blob, 0, truth).astype(np.uint8)
    rendered = sky_settings_for("rendered")  # the model fitted on rendered canyons, unsure of grey clouds
    without = segment_sky(img, dataclasses.replace(rendered, cloud_grey_ratio=0.0)).mask
    with_fill = segment_sky(img, rendered).mask
    assert np.mean(without[cloud] > 127) < 0.5  # the pixel classifier alone calls the cloud a building
    assert np.mean(with_fill[cloud] > 127) > 0.95
    assert np.mean(with_fill[blob] > 127) < 0.05
    assert sky_iou(with_fill, truth, CIRCLE_600) > sky_iou(without, truth, CIRCLE_600)


def test_quadratic_classifier_fit_and_use(drawn_sky: DrawnSky) -> None:
    imgs, masks = zip(*[drawn_sky(seed=s) for s in (1, 2)], strict=True)
    w = fit_sky_classifier(list(imgs), list(masks), max_samples=20_000, quadratic=True)
    assert len(w) == N_QUADRATIC_WEIGHTS == 55
    img, truth = drawn_sky(seed=3)
    seg = segment_sky(img, SkySettings(weights=w))
    assert sky_iou(seg.mask, truth, CIRCLE_600) > 0.97
    with pytest.raises(SkyImageError, match=r"has 7 values; expected 10 .* or 55"):
        segment_sky(img, SkySettings(weights=w[:7]))


def test_public_names_are_re_exported_from_their_homes() -> None:
    """``skyfactor.perception.sky`` keeps every name users import from it, as the same objects."""
    homes = (image_io, fisheye_circle, sky_models)
    for name in sky.__all__:
        obj = getattr(sky, name)
        owners = [m.__name__ for m in homes if name in m.__all__]
        assert len(owners) <= 1, (name, owners)
        if owners:
            assert obj is getattr(next(m for m in homes if m.__name__ == owners[0]), name), name
    for m in homes:
        internal = {"as_bgr_image", "resolve_circle", "ZERO_RUN_BYTES"}  # used by sky, not re-exported
        missing = {n for n in m.__all__ if n not in sky.__all__} - internal
        assert not missing, (m.__name__, missing)
