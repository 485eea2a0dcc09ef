"""Tests of the FOLIAGE visibility class, the vegetation cue, the lazy skyline and the one-call heading sweep."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skyfactor.perception.camera import DEFAULT_CAMERA
from skyfactor.perception.visibility import (
    Visibility,
    VisibilitySettings,
    boundary_distances,
    classify_satellites,
    vegetation_cue,
)

N = 1024
C = 511.5


def _el_for_radius(d_px: float) -> float:
    return math.pi / 2 - 2.0 * math.atan(d_px / (2.0 * 256.0))


def _three_class_mask() -> np.ndarray:
    """Datasets' convention: 255 sky, 128 vegetation, 0 building. A wall fills x < 400; one tree stands in the
    open sky on the right (east at heading 0), another in front of the wall on the left (west)."""
    yy, xx = np.mgrid[0:N, 0:N]
    m = np.where(np.hypot(xx - C, yy - C) <= 512, 255, 0).astype(np.uint8)
    m[:, :400] = 0
    m[np.hypot(xx - (C + 300), yy - C) <= 40] = 128  # tree with sky around it
    m[np.hypot(xx - (C - 300), yy - C) <= 40] = 128  # tree in front of the wall
    return m


SATS_EL = np.array([_el_for_radius(300), _el_for_radius(300), _el_for_radius(200), _el_for_radius(200)])
SATS_AZ = np.radians([90.0, 270.0, 90.0, 270.0])
"""Through the free-standing tree, through the tree before the wall, open sky, the wall."""


def test_foliage_where_the_sky_lies_behind_the_canopy() -> None:
    call = classify_satellites(_three_class_mask(), DEFAULT_CAMERA, SATS_EL, SATS_AZ, 0.0)
    assert call.classes == [Visibility.FOLIAGE, Visibility.NLOS, Visibility.LOS, Visibility.NLOS]
    # a decided class has a confidence above a coin flip; the foliage call is inside its tree (40 px disc)
    assert np.all(call.confidence > 0.5) and call.confidence[0] > 0.9
    assert not call.is_los[0] and not call.is_nlos[0]


def test_foliage_off_gives_the_binary_classes() -> None:
    off = classify_satellites(
        _three_class_mask(), DEFAULT_CAMERA, SATS_EL, SATS_AZ, 0.0, settings=VisibilitySettings(foliage=False)
    )
    assert off.classes == [Visibility.NLOS, Visibility.NLOS, Visibility.LOS, Visibility.NLOS]
    # vegetation (128) is never sky: a binary mask of the same scene gives the same classes
    binary = np.where(_three_class_mask() == 255, 255, 0).astype(np.uint8)
    assert classify_satellites(binary, DEFAULT_CAMERA, SATS_EL, SATS_AZ, 0.0).classes == off.classes


def test_a_canopy_up_to_the_zenith_is_foliage() -> None:
    m = _three_class_mask()
    yy, xx = np.mgrid[0:N, 0:N]
    m[(np.hypot(xx - C, yy - C) <= 330) & (xx >= 400)] = 128  # a crown over the camera
    call = classify_satellites(m, DEFAULT_CAMERA, SATS_EL[:1], SATS_AZ[:1], 0.0)
    assert call.classes == [Visibility.FOLIAGE]


def test_vegetation_cue_reads_green_pixels_only() -> None:
    img = np.zeros((20, 40, 3), np.uint8)
    img[:, :10] = (40, 120, 50)  # BGR leaves
    img[:, 10:20] = (128, 128, 128)  # concrete
    img[:, 20:30] = (230, 190, 150)  # blue sky
    img[:, 30:] = (2, 8, 2)  # green but too dark to tell
    xy = np.array([[4.0, 10.0], [14.0, 10.0], [24.0, 10.0], [34.0, 10.0], [-5.0, 3.0], [np.nan, 1.0]])
    np.testing.assert_array_equal(vegetation_cue(img, xy), [1.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_lazy_skyline_matches_the_full_profile() -> None:
    mask = _three_class_mask()
    lazy = classify_satellites(mask, DEFAULT_CAMERA, SATS_EL, SATS_AZ, 0.0, skyline=True).skyline
    full = classify_satellites(mask, DEFAULT_CAMERA, SATS_EL, SATS_AZ, 0.0, skyline=True).skyline
    assert lazy is not None and full is not None
    every = full.el_rad  # all bins computed at once
    az = np.random.default_rng(3).uniform(0.0, 2 * math.pi, 50)
    np.testing.assert_array_equal(lazy.at(az), full.at(az))
    np.testing.assert_array_equal(lazy.el_rad, every)
    # the wall (west) rises to about 90 deg - 2 atan(111.5 / 512) = 65.4 deg; the sky side opens at the horizon
    assert abs(math.degrees(float(lazy.at(math.radians(270.0)))) - 65.4) < 1.5
    assert float(lazy.at(math.radians(60.0))) < math.radians(2.0)


def test_boundary_distances_match_one_classification_per_heading() -> None:
    mask = _three_class_mask()
    rng = np.random.default_rng(5)
    el = rng.uniform(math.radians(20), math.radians(80), 12)
    az = rng.uniform(0.0, 2 * math.pi, 12)
    headings = np.radians([-7.5, 0.0, 3.0, 181.0])
    sd = boundary_distances(mask, DEFAULT_CAMERA, el, az, headings)
    for k, h in enumerate(headings):
        call = classify_satellites(mask, DEFAULT_CAMERA, el, az, float(h))
        np.testing.assert_allclose(sd[k], call.boundary_distance_px, atol=1e-6, equal_nan=True)


@pytest.mark.parametrize("value", [129, 191])
def test_mid_grey_mask_values_are_vegetation_not_sky(value: int) -> None:
    m = np.full((N, N), value, np.uint8)
    call = classify_satellites(m, DEFAULT_CAMERA, [math.radians(60.0)], [0.0], 0.0)
    assert call.classes == [Visibility.FOLIAGE]
    assert classify_satellites(m, DEFAULT_CAMERA, [math.radians(60.0)], [0.0], 0.0,
                               settings=VisibilitySettings(foliage=False)).classes == [Visibility.NLOS]  # fmt: skip


def test_sky_below_an_obstacle_is_a_reflection() -> None:
    """The height-field test: a patch of 'sky' in a wall (a window mirroring the sky) with wall above it."""
    yy, xx = np.mgrid[0:N, 0:N]
    m = np.where(np.hypot(xx - C, yy - C) <= 512, 255, 0).astype(np.uint8)
    m[:, :400] = 0
    m[np.hypot(xx - (C - 300), yy - C) <= 30] = 255  # the reflection, 300 px west of the centre
    el = np.array([_el_for_radius(300)])
    az = np.radians([270.0])
    call = classify_satellites(m, DEFAULT_CAMERA, el, az, 0.0)
    assert call.classes == [Visibility.NLOS] and 0.5 <= call.confidence[0] < 0.9
    plain = classify_satellites(
        m, DEFAULT_CAMERA, el, az, 0.0, settings=VisibilitySettings(sky_above_min=0.0)
    )
    assert plain.classes == [Visibility.LOS]
    # real sky with sky above it stays LOS at full confidence
    east = classify_satellites(m, DEFAULT_CAMERA, el, np.radians([90.0]), 0.0)
    assert east.classes == [Visibility.LOS] and east.confidence[0] > 0.99
