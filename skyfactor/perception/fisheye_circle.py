"""The fish-eye image circle: the region of a sky image that sees the sky, given or found in the image."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .image_io import as_bgr_image

__all__ = ["NO_CIRCLE_NOTE", "FisheyeCircle", "detect_circle", "find_circle", "resolve_circle"]

UInt8Array = npt.NDArray[np.uint8]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class FisheyeCircle:
    """The fish-eye image circle in input pixels (pixel centres at integers)."""

    cx_px: float
    """Centre x [px]."""
    cy_px: float
    """Centre y [px]."""
    radius_px: float
    """Radius [px]."""

    def mask(self, height: int, width: int) -> BoolArray:
        """``(height, width)`` True inside the circle."""
        yy, xx = np.ogrid[0:height, 0:width]
        return np.asarray((xx - self.cx_px) ** 2 + (yy - self.cy_px) ** 2 <= self.radius_px**2)

    @classmethod
    def centred(cls, height: int, width: int, radius_px: float | None = None) -> FisheyeCircle:
        """Circle centred in the frame; radius defaults to half the shorter side."""
        r = min(height, width) / 2.0 if radius_px is None else float(radius_px)
        return cls((width - 1) / 2.0, (height - 1) / 2.0, r)


NO_CIRCLE_NOTE = "no fish-eye circle found (no white or black border): the inscribed circle is used"
"""The remark a segmentation carries when :func:`find_circle` found no circle and the inscribed one was used."""


def detect_circle(image: npt.ArrayLike, white_level: int = 235) -> FisheyeCircle:
    """The fish-eye circle of an image that is white (or black) outside it, else the centred inscribed circle.

    The image is reduced to about 128 px, pixels that are not near-white (and not near-black) are taken as
    the disc, holes are filled, and the circle has the disc's centroid and area-equivalent radius.
    """
    img, _ = as_bgr_image(image)
    found = find_circle(img, white_level)
    return found if found is not None else FisheyeCircle.centred(*img.shape[:2])


def find_circle(image: npt.ArrayLike, white_level: int = 235) -> FisheyeCircle | None:
    """The fish-eye circle as :func:`detect_circle` finds it, or None when the image has no such border."""
    import cv2

    img, _ = as_bgr_image(image)
    h, w = img.shape[:2]
    s = min(1.0, 128.0 / max(h, w))
    small = cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    lo = small.min(axis=2)
    hi = small.max(axis=2)
    for outside in (lo >= white_level, hi <= 8):
        # the exterior is what is connected to the frame border
        border = np.concatenate([outside[0], outside[-1], outside[:, 0], outside[:, -1]])
        if border.mean() < 0.5:
            continue
        n, labels = cv2.connectedComponents(outside.astype(np.uint8), connectivity=4)
        edge_labels = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        edge_labels = edge_labels[edge_labels > 0]
        exterior = np.isin(labels, edge_labels) & outside
        disc = ~exterior
        area = float(disc.sum())
        if area < 0.2 * disc.size or exterior.sum() < 0.02 * disc.size:
            continue
        ys, xs = np.nonzero(disc)
        cx = (float(xs.mean()) + 0.5) / s - 0.5
        cy = (float(ys.mean()) + 0.5) / s - 0.5
        r = math.sqrt(area / math.pi) / s
        del n
        return FisheyeCircle(cx, cy, r)
    return None


def resolve_circle(
    img: UInt8Array, circle: FisheyeCircle | float | None, notes: list[str] | None = None
) -> FisheyeCircle:
    """The region of interest: the given circle, a centred one of the given radius, or the detected one.

    When no circle is found in the image the inscribed circle is used and :data:`NO_CIRCLE_NOTE` is appended
    to ``notes`` (when given).
    """
    if circle is None:
        found = find_circle(img)
        if found is not None:
            return found
        if notes is not None:
            notes.append(NO_CIRCLE_NOTE)
        return FisheyeCircle.centred(*img.shape[:2])
    if isinstance(circle, FisheyeCircle):
        return circle
    h, w = img.shape[:2]
    return FisheyeCircle.centred(h, w, float(circle))
