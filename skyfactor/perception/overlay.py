"""Pictures for people: a fish-eye image tinted by its sky / vegetation / building mask."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from .fisheye_circle import FisheyeCircle

__all__ = ["class_overlay"]


def class_overlay(
    image: npt.ArrayLike, mask: npt.NDArray[np.uint8], circle: FisheyeCircle | None = None
) -> npt.NDArray[np.uint8]:
    """BGR picture: ``image`` (H, W) or (H, W, 3+) tinted by ``mask`` (H, W; 255 sky blue, 128 vegetation
    green, 0 building red), left as it is outside ``circle`` and with the circle drawn when it is given."""
    img = np.asarray(image)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    img = np.ascontiguousarray(img[:, :, :3])
    tint = np.zeros_like(img)
    tint[mask == 255] = (255, 128, 0)
    tint[mask == 128] = (0, 200, 0)
    tint[mask == 0] = (0, 0, 220)
    out = np.asarray(cv2.addWeighted(img, 0.6, tint, 0.4, 0.0), dtype=np.uint8)
    if circle is not None:
        outside = ~circle.mask(*img.shape[:2])
        out[outside] = img[outside]
        centre = (round(circle.cx_px), round(circle.cy_px))
        cv2.circle(out, centre, round(circle.radius_px), (255, 255, 255), max(1, img.shape[0] // 400))
    return out
