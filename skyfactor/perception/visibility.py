"""Satellite visibility (LOS / NLOS / foliage / unknown) with a confidence, from a sky mask and a camera model.

Two rules (``method=``):

- ``'paper'`` (Bai, Wen, Hsu 2020, Algorithm 1 as we read it): march from the image centre (principal point)
  along the ray towards the satellite in steps of ``delta_d_pix = 5`` px; the satellite's image point is the
  first step at or beyond its projected distance ``d`` (so positions are quantised to 5 px along the ray).
  The binary image there is read as an *obstacle* image (255 = obstacle, i.e. ``255 - sky mask``); the
  satellite is NLOS if the mean obstacle value within a disc of radius ``R_s`` around that point exceeds
  ``V_threshold = 50`` (about a fifth of the disc blocked), else LOS. The paper does not state ``R_s``; we use
  5 px at the default 1024 px camera.
- ``'default'``: the class is the side of the sky boundary the exact satellite pixel lies on, read from a
  bilinearly interpolated signed distance field of the mask (positive in sky), so the class and the distance
  to the boundary cannot disagree; then a height-field test (buildings have no overhangs): a satellite on sky
  with less than ``sky_above_min`` of sky above it, up to the zenith along its azimuth, is NLOS (sky seen below
  an obstacle is a reflection in glass or a window), with a confidence below 0.9.

Confidence (both methods) is the probability that the class is right given where the boundary is::

    sigma_px^2 = (|d pixel / d heading| sigma_heading)^2 + sigma_calib_px^2 + sigma_boundary_px^2
    P = Phi(|s| / sigma_px),      confidence = 0.5 + (P - 0.5) c

with ``s`` the signed distance [input px] from the satellite pixel to the nearest sky / obstacle boundary,
``|d pixel / d heading|`` from :func:`skyfactor.perception.camera.heading_rate_px_per_rad` (the radius ``d``
for the paper's camera), ``sigma_boundary_px`` the segmentation's boundary uncertainty (one work pixel) and
``c`` in [0, 1] the segmentation's local cleanliness (:attr:`SkySegmentation.confidence_work`, 1 for a given
binary mask). On a boundary the confidence is 0.5; deep in clean sky or deep behind a wall it tends to 1.
Dividing ``s`` and ``sigma_px`` by the local image scale (px per rad) gives the same ratio in radians on the
sky; :attr:`VisibilityCall.boundary_distance_rad` reports ``s`` that way.

FOLIAGE: a satellite the rule calls NLOS whose pixel falls on vegetation is FOLIAGE (through a canopy:
attenuated, not reflected) when the sky is what lies behind the canopy. Going up in elevation along the
satellite's azimuth from its pixel in steps of ``foliage_step_rad``, and left and right along its elevation
(up to ``foliage_side_rad``), the first sample that is not vegetation must be sky each time (a street tree
seen against a tower hides part of the tower's facade: NLOS), or the canopy goes on. Vegetation comes
from, in this order, a three-class mask (128 = vegetation, the datasets'
convention), a segmentation's ``vegetation_prob_work`` map (work resolution, the three-class segmenter's
interface), or the excess-green colour cue ``ExG = (2 g - r - b) / (r + g + b)`` (Woebbecke et al. 1995) of a
colour image, read only at the pixels the search visits (:func:`vegetation_cue`). The confidence of a
FOLIAGE call is the NLOS call's confidence (the pixel is not sky) times the vegetation probability at the
pixel.

Satellites below ``min_elevation_rad``, outside the image or the fish-eye circle, or without a usable image
are ``UNKNOWN`` with confidence 0 and an :class:`~skyfactor.perception.classes.UnknownReason`
(``BELOW_HORIZON``, ``OUTSIDE_IMAGE``, ``OUTSIDE_CIRCLE``, ``NO_IMAGE``, ``UNDECIDED`` with the segmentation's
reason as the detail). The classes and reasons are the vocabulary of :mod:`skyfactor.perception.classes`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from .camera import CameraMount, heading_rate_px_per_rad, sky_direction_to_pixel
from .camera_models import CameraModel, local_scale_px_per_rad
from .classes import UnknownReason, Visibility, VisibilityMethod
from .fisheye_circle import FisheyeCircle
from .sky import SkySegmentation, segment_sky, segment_sky_paper
from .sky_models import SkySettings

__all__ = [
    "SkylineProfile",
    "UnknownReason",
    "Visibility",
    "VisibilityCall",
    "VisibilityMethod",
    "VisibilitySettings",
    "boundary_distances",
    "camera_for_image",
    "classify_satellites",
    "skyline_profile",
]

FloatArray = npt.NDArray[np.float64]
F32Array = npt.NDArray[np.float32]
IntArray = npt.NDArray[np.int8]


@dataclass(frozen=True)
class VisibilitySettings:
    """Settings of :func:`classify_satellites`."""

    sigma_heading_rad: float = math.radians(2.0)
    """1-sigma error of the AHRS / vehicle heading [rad]."""
    sigma_calib_px: float = 2.0
    """1-sigma error of a projected pixel from calibration and mounting [px at the camera's resolution]."""
    min_elevation_rad: float = 0.0
    """Satellites below this elevation are UNKNOWN (``UnknownReason.BELOW_HORIZON``)."""
    paper_step_px: float = 5.0
    """``delta_d_pix``: ray-march step of the paper's rule [px at the camera's resolution]."""
    paper_radius_px: float = 5.0
    """``R_s``: disc radius of the paper's rule [px at the camera's resolution]."""
    paper_threshold: float = 50.0
    """``V_threshold``: NLOS if the mean obstacle value (0..255) in the disc exceeds it."""
    skyline_step_rad: float = math.radians(0.5)
    """Elevation step of the skyline search (:func:`skyline_profile`)."""
    skyline_bins: int = 720
    """Azimuth bins of the skyline profile."""
    skyline_run: int = 3
    """Consecutive sky samples that make the skyline (a reflection in a window is not the sky)."""
    foliage: bool = True
    """Decide FOLIAGE where vegetation evidence exists (False: every obstacle is NLOS, as before the class)."""
    foliage_step_rad: float = math.radians(1.0)
    """Elevation step of the search for what lies behind a canopy [rad]."""
    sky_above_min: float = 0.75
    """The default rule's height-field test: a satellite on sky is LOS only if at least this fraction of the
    samples above it (same azimuth, up to the zenith) is sky too, else NLOS (sky seen below an obstacle is a
    reflection in glass or a window); 0 turns the test off."""
    foliage_side_rad: float = math.radians(45.0)
    """How far the search for what lies behind a canopy goes left and right of the satellite [rad on the sky]."""
    vegetation_exg_min: float = 0.08
    """Excess green ``(2 g - r - b) / (r + g + b)`` above which a pixel of a colour image is vegetation."""
    vegetation_min_grey: float = 12.0
    """Pixels darker than this mean grey level (0..255) carry no colour cue (not vegetation)."""


@dataclass(frozen=True)
class VisibilityCall:
    """Visibility of N satellites at one epoch (structure of arrays)."""

    cls: IntArray
    """(N,) int8 :class:`Visibility` codes."""
    confidence: FloatArray
    """(N,) probability in [0, 1] that the class is right (0 for UNKNOWN)."""
    pixel_xy: FloatArray
    """(N, 2) satellite pixel [px at the camera's resolution]; NaN where it does not project."""
    reason: tuple[UnknownReason, ...]
    """(N,) ``UnknownReason.NONE`` for a decided class, else why it is UNKNOWN."""
    reason_detail: tuple[str, ...]
    """(N,) more about the reason ('' mostly; the segmentation's reason for ``UNDECIDED``)."""
    boundary_distance_px: FloatArray
    """(N,) signed distance to the nearest sky boundary [px], positive in sky; NaN when UNKNOWN."""
    boundary_distance_rad: FloatArray
    """(N,) the same distance as an angle on the sky [rad]."""
    sigma_px: FloatArray
    """(N,) total 1-sigma pixel uncertainty used for the confidence [px]."""
    skyline: SkylineProfile | None = None
    """The skyline around the camera (``classify_satellites(..., skyline=True)`` with a usable image)."""

    @property
    def classes(self) -> list[Visibility]:
        """The classes as enum members."""
        return [Visibility(int(c)) for c in self.cls]

    @property
    def is_los(self) -> npt.NDArray[np.bool_]:
        """(N,) True where the class is LOS."""
        return np.asarray(self.cls == Visibility.LOS)

    @property
    def is_nlos(self) -> npt.NDArray[np.bool_]:
        """(N,) True where the class is NLOS."""
        return np.asarray(self.cls == Visibility.NLOS)


# ----------------------------------------------------------------------------------------------- helpers
def _bilinear(img: npt.NDArray[np.floating], xy: FloatArray) -> FloatArray:
    """Bilinear samples of a 2-D map at ``(N, 2)`` pixel coordinates (clamped to the map)."""
    h, w = img.shape
    x = np.clip(xy[:, 0], 0.0, w - 1.0)
    y = np.clip(xy[:, 1], 0.0, h - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.intp), w - 2 if w > 1 else 0)
    y0 = np.minimum(np.floor(y).astype(np.intp), h - 2 if h > 1 else 0)
    x1 = np.minimum(x0 + 1, w - 1)
    y1 = np.minimum(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    a = img[y0, x0] * (1 - fx) + img[y0, x1] * fx
    b = img[y1, x0] * (1 - fx) + img[y1, x1] * fx
    return np.asarray(a * (1 - fy) + b * fy, dtype=np.float64)


def _signed_distance(sky: npt.NDArray[np.bool_]) -> F32Array:
    """Signed distance [px] to the sky boundary, positive in sky, +-0.5 at pixels next to it."""
    import cv2

    s8 = sky.astype(np.uint8)
    d_in = cv2.distanceTransform(s8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    d_out = cv2.distanceTransform(1 - s8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.asarray(np.where(sky, d_in - 0.5, -(d_out - 0.5)), np.float32)


def _phi(x: FloatArray) -> FloatArray:
    from scipy.special import ndtr

    return np.asarray(ndtr(x), dtype=np.float64)


@dataclass(frozen=True)
class _Maps:
    """Maps in a work frame plus the transform from camera pixels to it."""

    sky: npt.NDArray[np.bool_]
    cleanliness: F32Array | None
    scale: float  # work px per camera px
    origin: tuple[float, float]  # camera edge coordinates of the work frame's corner
    circle: FisheyeCircle | None
    valid: bool
    reason: str
    full_mask: npt.NDArray[np.uint8] | None  # camera-resolution mask for the paper rule
    vegetation: F32Array | None = None  # vegetation probability in the work frame (None: no evidence)
    colour: npt.NDArray[np.uint8] | None = None  # camera-resolution BGR image for the colour cue

    @property
    def has_vegetation(self) -> bool:
        return self.vegetation is not None or self.colour is not None

    def vegetation_at(self, wxy: FloatArray, settings: VisibilitySettings, smooth: bool = True) -> FloatArray:
        """Vegetation probability at work coordinates ``(N, 2)`` (bilinear on a map, or the colour cue)."""
        if self.vegetation is not None:
            if smooth:
                return np.clip(_bilinear(self.vegetation, wxy), 0.0, 1.0)
            return _sample_nearest(self.vegetation, wxy)
        if self.colour is None:
            return np.zeros(wxy.shape[0])
        cam_xy = (wxy + 0.5) / self.scale + np.asarray(self.origin) - 0.5
        return vegetation_cue(self.colour, cam_xy, settings)

    def to_work(self, xy: FloatArray) -> FloatArray:
        return np.asarray((xy - np.asarray(self.origin) + 0.5) * self.scale - 0.5)


def _segmentation_vegetation(seg: SkySegmentation) -> F32Array | None:
    """The segmentation's vegetation probability at work resolution, when it has one (three-class)."""
    veg = getattr(seg, "vegetation_prob_work", None)
    if veg is None:
        return None
    v = np.asarray(veg, dtype=np.float32)
    return v if v.shape == seg.logit_work.shape else None


def vegetation_cue(
    image: npt.NDArray[np.generic], pixels_xy: FloatArray, settings: VisibilitySettings = VisibilitySettings()
) -> FloatArray:
    """(N,) vegetation probability (0 or 1) from the colour of a BGR image at camera pixels ``(N, 2)``.

    A pixel is vegetation where the mean colour of its 3 x 3 neighbourhood has an excess green
    ``(2 g - r - b) / (r + g + b)`` above ``settings.vegetation_exg_min`` and a mean grey level above
    ``settings.vegetation_min_grey``; 0 outside the image or at NaN. Only the pixels asked for are read.
    """
    img = np.asarray(image)
    h, w = img.shape[:2]
    xy = np.nan_to_num(np.asarray(pixels_xy, dtype=np.float64), nan=-10.0)
    xi = np.rint(xy[:, 0]).astype(np.intp)
    yi = np.rint(xy[:, 1]).astype(np.intp)
    inside = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
    out = np.zeros(xi.shape[0])
    if not np.any(inside):
        return out
    off = np.arange(-1, 2)
    xs = np.clip(xi[inside, None, None] + off[None, None, :], 0, w - 1)
    ys = np.clip(yi[inside, None, None] + off[None, :, None], 0, h - 1)
    bgr = img[ys, xs].reshape(-1, 9, 3).astype(np.float64).mean(axis=1)
    b, g, r = bgr[:, 0], bgr[:, 1], bgr[:, 2]
    total = b + g + r
    exg = (2.0 * g - r - b) / np.maximum(total, 1.0)
    out[inside] = (exg > settings.vegetation_exg_min) & (total > 3.0 * settings.vegetation_min_grey)
    return out


def _maps_from_input(
    data: SkySegmentation | npt.NDArray[np.generic] | None,
    camera: CameraModel,
    method: VisibilityMethod,
    sky_settings: SkySettings | None = None,
    settings: VisibilitySettings = VisibilitySettings(),
) -> _Maps | None:
    foliage = settings.foliage
    if data is None:
        return None
    if isinstance(data, SkySegmentation):
        seg = data
        if seg.shape != (camera.height, camera.width):
            raise ConfigError(
                f"the segmentation is {seg.shape[1]} x {seg.shape[0]} px but the camera is "
                f"{camera.width} x {camera.height}; use camera.scaled({seg.shape[1]}, {seg.shape[0]})"
            )
        return _Maps(
            sky=seg.mask_work > 0,
            cleanliness=seg.confidence_work,
            scale=seg.scale,
            origin=seg.origin_px,
            circle=seg.circle,
            valid=seg.valid,
            reason=seg.reason,
            full_mask=seg.mask if method is VisibilityMethod.PAPER else None,
            vegetation=_segmentation_vegetation(seg),
        )
    arr = np.asarray(data)
    if arr.ndim not in (2, 3) or arr.shape[0] != camera.height or arr.shape[1] != camera.width:
        raise ConfigError(
            f"the image / mask has shape {arr.shape} but the camera is {camera.width} x {camera.height}; "
            "pass an (H, W) sky mask or (H, W, 3) image of the camera's size, or rescale the camera"
        )
    horizon = FisheyeCircle(*camera.principal_point, camera.horizon_radius_px())
    if arr.ndim == 3:  # a colour image: segment it here
        if method is VisibilityMethod.PAPER:
            mask = segment_sky_paper(arr, circle=horizon)
            colour = np.asarray(arr, np.uint8) if foliage else None
            return _Maps(np.asarray(mask > 127), None, 1.0, (0.0, 0.0), horizon, True, "", mask, None, colour)
        seg = segment_sky(arr, sky_settings or SkySettings(), circle=horizon)
        maps = _maps_from_input(seg, camera, method, settings=settings)
        if foliage and maps is not None and maps.vegetation is None and maps.valid:
            maps = replace(maps, colour=np.asarray(arr, np.uint8))
        return maps
    # a mask: 255 sky, 128 vegetation (three-class), 0 building / not sky
    sky = np.asarray(arr > 191, dtype=np.bool_)
    is_veg = (arr > 63) & ~sky
    veg = is_veg.astype(np.float32) if foliage and np.any(is_veg) else None
    return _Maps(sky, None, 1.0, (0.0, 0.0), None, True, "", np.where(sky, 255, 0).astype(np.uint8), veg)


def _sample_nearest(img: npt.NDArray[np.generic], xy: FloatArray, fill: float = 0.0) -> FloatArray:
    """Nearest-pixel samples of a 2-D map at ``(N, 2)`` work coordinates; ``fill`` outside or at NaN."""
    h, w = img.shape
    xi = np.rint(np.nan_to_num(xy[:, 0], nan=-1.0)).astype(np.intp)
    yi = np.rint(np.nan_to_num(xy[:, 1], nan=-1.0)).astype(np.intp)
    inside = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
    out = np.full(xi.shape, fill, dtype=np.float64)
    out[inside] = img[yi[inside], xi[inside]]
    return out


def _sky_above(
    maps: _Maps,
    camera: CameraModel,
    el: FloatArray,
    az: FloatArray,
    heading_rad: float,
    mount: CameraMount,
    settings: VisibilitySettings,
) -> FloatArray:
    """(N,) fraction of sky among the samples above each direction up to the zenith (same azimuth, steps of
    ``settings.foliage_step_rad``); vegetation samples count for neither side; 1 when none is left."""
    step = settings.foliage_step_rad
    k = np.arange(1, max(2, math.ceil((math.pi / 2) / step) + 1))
    eg = el[:, None] + step * k[None, :]
    valid = eg < math.pi / 2
    eg = np.minimum(eg, math.pi / 2 - 1e-6)
    ag = np.broadcast_to(az[:, None], eg.shape)
    pix, _ = sky_direction_to_pixel(camera, eg.ravel(), ag.ravel(), heading_rad, mount)
    w = maps.to_work(pix)
    sky = (_sample_nearest(maps.sky.astype(np.float32), w) > 0.5).reshape(eg.shape)
    counted = valid.copy()
    if maps.has_vegetation:
        counted &= ~(maps.vegetation_at(w, settings, smooth=False) >= 0.5).reshape(eg.shape)
    n = counted.sum(axis=1)
    return np.where(n > 0, (sky & counted).sum(axis=1) / np.maximum(n, 1), 1.0)


def _first_beyond_canopy(
    maps: _Maps,
    camera: CameraModel,
    eg: FloatArray,
    ag: FloatArray,
    heading_rad: float,
    mount: CameraMount,
    settings: VisibilitySettings,
) -> npt.NDArray[np.bool_]:
    """(S,) along each row of sample directions ``eg``, ``ag`` ``(S, K)``: the first sample off the vegetation
    is sky, or every sample is vegetation (no evidence against it)."""
    pix, _ = sky_direction_to_pixel(camera, eg.ravel(), ag.ravel(), heading_rad, mount)
    w = maps.to_work(pix)
    veg = (maps.vegetation_at(w, settings, smooth=False) >= 0.5).reshape(eg.shape)
    sky = (_sample_nearest(maps.sky.astype(np.float32), w) > 0.5).reshape(eg.shape)
    not_veg = ~veg
    first = np.argmax(not_veg, axis=1)
    return np.asarray(~not_veg.any(axis=1) | sky[np.arange(eg.shape[0]), first])


def _foliage(
    maps: _Maps,
    camera: CameraModel,
    el: FloatArray,
    az: FloatArray,
    wxy: FloatArray,
    heading_rad: float,
    mount: CameraMount,
    settings: VisibilitySettings,
) -> tuple[npt.NDArray[np.bool_], FloatArray]:
    """FOLIAGE flags of N obstructed satellites (work coordinates ``wxy``) and the vegetation probability at
    their pixels: on vegetation, and the first sample off the canopy is sky going up (same azimuth) and going
    left and right (same elevation): the sky continues behind the canopy."""
    p_veg = maps.vegetation_at(wxy, settings)
    on_veg = p_veg >= 0.5
    fol = np.zeros(el.shape, dtype=bool)
    if not np.any(on_veg):
        return fol, p_veg
    sel = np.flatnonzero(on_veg)
    step = settings.foliage_step_rad
    k = np.arange(1, max(2, math.ceil((math.pi / 2) / step) + 1))
    up = np.minimum(el[sel, None] + step * k[None, :], math.pi / 2 - 1e-6)  # (S, K) up to the zenith
    ok = _first_beyond_canopy(
        maps, camera, up, np.broadcast_to(az[sel, None], up.shape), heading_rad, mount, settings
    )
    d_az = step / np.maximum(np.cos(el[sel]), 0.05)  # the same angle on the sky as the elevation step
    n_side = max(2, math.ceil(settings.foliage_side_rad / step))
    ks = np.arange(1, n_side + 1)
    e_side = np.broadcast_to(el[sel, None], (sel.size, n_side))
    for sign in (1.0, -1.0):
        a_side = az[sel, None] + sign * d_az[:, None] * ks[None, :]
        ok &= _first_beyond_canopy(maps, camera, e_side, a_side, heading_rad, mount, settings)
    fol[sel] = ok
    return fol, p_veg


def _paper_rule(
    full_mask: npt.NDArray[np.uint8], camera: CameraModel, pix: FloatArray, settings: VisibilitySettings
) -> tuple[npt.NDArray[np.bool_], FloatArray]:
    """NLOS flags and the marched points ``(N, 2)`` of the paper's Algorithm 1."""
    cx, cy = camera.principal_point
    v = pix - np.array([cx, cy])
    d = np.hypot(v[:, 0], v[:, 1])
    step = settings.paper_step_px
    k = np.ceil(d / step - 1e-9)
    dm = k * step
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(d[:, None] > 0, v / np.maximum(d, 1e-12)[:, None], 0.0)
    pts = np.array([cx, cy]) + u * dm[:, None]
    r = settings.paper_radius_px
    ri = math.ceil(r)
    oy, ox = np.mgrid[-ri : ri + 1, -ri : ri + 1]
    disc = ox**2 + oy**2 <= r * r
    ox, oy = ox[disc], oy[disc]
    h, w = full_mask.shape
    px = np.clip(np.rint(pts[:, 0])[:, None].astype(np.intp) + ox[None, :], 0, w - 1)
    py = np.clip(np.rint(pts[:, 1])[:, None].astype(np.intp) + oy[None, :], 0, h - 1)
    obstacle = 255.0 - full_mask[py, px].astype(np.float64)
    return np.asarray(obstacle.mean(axis=1) > settings.paper_threshold), pts


# ----------------------------------------------------------------------------------------------- API
def camera_for_image(camera: CameraModel, image: npt.NDArray[np.generic]) -> CameraModel:
    """``camera`` at the size of ``image`` (``(H, W[, 3])``): itself when the sizes agree, else scaled.

    Raises :class:`~skyfactor.errors.ConfigError` when the aspect ratios differ (a different camera, or a
    cropped image): scaling would move every pixel.
    """
    h, w = image.shape[:2]
    if (camera.width, camera.height) == (w, h):
        return camera
    if abs(camera.width / camera.height - w / h) > 1e-3:
        raise ConfigError(
            f"image {w}x{h} does not match the camera {camera.width}x{camera.height} (aspect ratio "
            f"{w / h:.4f} vs {camera.width / camera.height:.4f}); check the [camera] width and height"
        )
    return camera.scaled(w, h)


def classify_satellites(
    mask_or_segmentation: SkySegmentation | npt.NDArray[np.generic] | None,
    camera: CameraModel,
    el_rad: npt.ArrayLike,
    az_rad: npt.ArrayLike,
    heading_rad: float,
    *,
    mount: CameraMount = CameraMount(),
    settings: VisibilitySettings = VisibilitySettings(),
    method: VisibilityMethod | str = VisibilityMethod.DEFAULT,
    sky_settings: SkySettings | None = None,
    skyline: bool = False,
) -> VisibilityCall:
    """LOS / NLOS / UNKNOWN and confidence for satellites at ``el_rad``, ``az_rad`` ``(N,)`` [rad].

    ``mask_or_segmentation`` is a :class:`SkySegmentation`, an ``(H, W)`` sky mask (255 = sky), an
    ``(H, W, 3)`` BGR image (segmented here with the camera's horizon circle) or None (every satellite
    UNKNOWN, reason ``NO_IMAGE``). ``camera`` must have the image's size. ``heading_rad`` is the vehicle
    heading, clockwise from north; see :mod:`skyfactor.perception.camera` for the frames. ``sky_settings``
    (default :class:`SkySettings`) segments an image passed in (e.g. ``sky_settings_for(camera's sky model)``).
    ``skyline=True`` also returns the :class:`SkylineProfile` of the image (for the LiDAR's reflection checks).
    """
    m = VisibilityMethod(method)
    el = np.atleast_1d(np.asarray(el_rad, dtype=np.float64))
    az = np.atleast_1d(np.asarray(az_rad, dtype=np.float64))
    if el.shape != az.shape or el.ndim != 1:
        raise ConfigError(
            f"el_rad and az_rad must be 1-D arrays of one length, got {el.shape} and {az.shape}"
        )
    n = el.size
    cls = np.full(n, Visibility.UNKNOWN, np.int8)
    conf = np.zeros(n)
    sd_px = np.full(n, np.nan)
    sd_rad = np.full(n, np.nan)
    sig = np.full(n, np.nan)
    reason = np.full(n, UnknownReason.NONE.value, dtype=object)
    detail = np.full(n, "", dtype=object)
    pix, in_img = sky_direction_to_pixel(camera, el, az, heading_rad, mount)

    maps = _maps_from_input(mask_or_segmentation, camera, m, sky_settings, settings)
    below = el < settings.min_elevation_rad
    reason[~in_img] = UnknownReason.OUTSIDE_IMAGE.value
    reason[below] = UnknownReason.BELOW_HORIZON.value
    if maps is None:
        reason[reason == ""] = UnknownReason.NO_IMAGE.value
    elif not maps.valid:
        detail[reason == ""] = maps.reason
        reason[reason == ""] = UnknownReason.UNDECIDED.value
    elif maps.circle is not None:
        c = maps.circle
        with np.errstate(invalid="ignore"):
            outside = np.hypot(pix[:, 0] - c.cx_px, pix[:, 1] - c.cy_px) > c.radius_px
        reason[(reason == "") & outside] = UnknownReason.OUTSIDE_CIRCLE.value
    ok = reason == ""
    if maps is not None and np.any(ok):
        sdf = _signed_distance(maps.sky)
        wxy = maps.to_work(pix[ok])
        s_px = _bilinear(sdf, wxy) / maps.scale
        clean = _bilinear(maps.cleanliness, wxy) if maps.cleanliness is not None else np.ones(len(wxy))
        rate = heading_rate_px_per_rad(camera, el[ok], az[ok], heading_rad, mount)
        sigma = np.sqrt(
            (rate * settings.sigma_heading_rad) ** 2 + settings.sigma_calib_px**2 + (1.0 / maps.scale) ** 2
        )
        if m is VisibilityMethod.PAPER:
            assert maps.full_mask is not None
            nlos, _ = _paper_rule(maps.full_mask, camera, pix[ok], settings)
        else:
            nlos = s_px <= 0.0
        # distance to the boundary that would flip the decided class
        dist = np.where(nlos, -s_px, s_px)
        p = _phi(dist / sigma)
        conf_ok = np.clip(0.5 + (p - 0.5) * np.clip(clean, 0.0, 1.0), 0.0, 1.0)
        if m is VisibilityMethod.DEFAULT and settings.sky_above_min > 0.0 and np.any(~nlos):
            # buildings are a height field: sky with obstacles above it is a reflection (a window, glass)
            cand = np.flatnonzero(~nlos)
            frac = _sky_above(maps, camera, el[ok][cand], az[ok][cand], heading_rad, mount, settings)
            flip = frac < settings.sky_above_min
            nlos = nlos.copy()
            nlos[cand[flip]] = True
            conf_ok[cand[flip]] = 0.5 + 0.4 * (1.0 - frac[flip] / settings.sky_above_min)
            conf_ok[cand[~flip]] = np.minimum(conf_ok[cand[~flip]], 0.5 + 0.5 * frac[~flip])
        cls[ok] = np.where(nlos, Visibility.NLOS, Visibility.LOS)
        conf[ok] = conf_ok
        if settings.foliage and maps.has_vegetation and np.any(nlos):
            idx = np.flatnonzero(ok)[nlos]
            fol, p_veg = _foliage(maps, camera, el[idx], az[idx], wxy[nlos], heading_rad, mount, settings)
            cls[idx[fol]] = Visibility.FOLIAGE
            conf[idx[fol]] = conf[idx[fol]] * p_veg[fol]
        sd_px[ok] = s_px
        d_cam = _sky_dirs_for_scale(el[ok], az[ok], heading_rad, mount)
        scale = local_scale_px_per_rad(camera, d_cam).mean(axis=1)
        sd_rad[ok] = s_px / scale
        sig[ok] = sigma

    return VisibilityCall(
        cls=cls,
        confidence=conf,
        pixel_xy=pix,
        reason=tuple(UnknownReason(r) for r in reason),
        reason_detail=tuple(str(d) for d in detail),
        boundary_distance_px=sd_px,
        boundary_distance_rad=sd_rad,
        sigma_px=sig,
        skyline=(
            skyline_profile(maps, camera, heading_rad, mount, settings)
            if skyline and maps is not None and maps.valid
            else None
        ),
    )


class SkylineProfile:
    """Where the sky begins above the horizon, per azimuth around the camera (world azimuths).

    ``SkylineProfile(az_rad, el_rad)`` holds a computed profile; :func:`skyline_profile` returns a lazy one
    that computes an azimuth bin the first time :meth:`at` asks for it (a LiDAR reflection check reads a few
    bins of the 720; the answer is the same as computing them all).
    """

    __slots__ = ("_column", "_el", "_known", "az_rad")

    def __init__(
        self,
        az_rad: FloatArray,
        el_rad: FloatArray | None = None,
        column: Callable[[npt.NDArray[np.int64]], FloatArray] | None = None,
    ) -> None:
        if (el_rad is None) == (column is None):
            raise ValueError("SkylineProfile needs either the elevations or a column function, not both")
        self.az_rad: FloatArray = np.asarray(az_rad, dtype=np.float64)
        """(K,) azimuth bin centres, clockwise from north, ascending over [0, 2 pi)."""
        k = self.az_rad.size
        self._el = np.full(k, np.nan) if el_rad is None else np.asarray(el_rad, dtype=np.float64)
        self._known = np.full(k, el_rad is not None)
        self._column = column

    def _fill(self, bins: npt.NDArray[np.int64]) -> None:
        missing = np.unique(bins[~self._known[bins]])
        if missing.size and self._column is not None:  # only the bins asked for (queries are spread out)
            self._el[missing] = self._column(missing)
            self._known[missing] = True

    @property
    def el_rad(self) -> FloatArray:
        """(K,) elevation at which the first run of sky begins going up from the horizon [rad]; NaN when none
        (no sky along that azimuth, or it leaves the image)."""
        self._fill(np.arange(self.az_rad.size, dtype=np.int64))
        return self._el

    def at(self, az_rad: npt.ArrayLike) -> FloatArray:
        """Skyline elevation [rad] at azimuths ``az_rad`` (nearest bin)."""
        a = np.mod(np.asarray(az_rad, dtype=np.float64), 2 * math.pi)
        k = self.az_rad.size
        i = np.mod(np.rint(a / (2 * math.pi) * k - 0.5).astype(np.int64), k)
        self._fill(np.atleast_1d(i))
        return np.asarray(self._el[i])


def skyline_profile(
    maps: _Maps,
    camera: CameraModel,
    heading_rad: float,
    mount: CameraMount,
    settings: VisibilitySettings = VisibilitySettings(),
) -> SkylineProfile:
    """The :class:`SkylineProfile` of a segmented image (``settings.skyline_bins`` azimuths, computed lazily)."""
    step = settings.skyline_step_rad
    n_az = settings.skyline_bins
    az = np.asarray((np.arange(n_az) + 0.5) * (2 * math.pi / n_az), dtype=np.float64)
    el = np.arange(0.5 * step, math.pi / 2, step)
    run = settings.skyline_run

    def column(bins: npt.NDArray[np.int64]) -> FloatArray:
        eg, ag = np.meshgrid(el, az[bins])  # (B, L)
        pix, ok = sky_direction_to_pixel(camera, eg.ravel(), ag.ravel(), heading_rad, mount)
        wxy = maps.to_work(pix)
        h, w = maps.sky.shape
        xi = np.rint(np.nan_to_num(wxy[:, 0], nan=-1.0)).astype(np.intp)
        yi = np.rint(np.nan_to_num(wxy[:, 1], nan=-1.0)).astype(np.intp)
        inside = ok & (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
        sky = np.zeros(xi.shape, dtype=bool)
        sky[inside] = maps.sky[yi[inside], xi[inside]]
        if maps.circle is not None:
            c = maps.circle
            with np.errstate(invalid="ignore"):
                sky &= np.hypot(pix[:, 0] - c.cx_px, pix[:, 1] - c.cy_px) <= c.radius_px
        sky = sky.reshape(eg.shape)
        nb = bins.size
        csum = np.concatenate([np.zeros((nb, 1), np.int64), np.cumsum(sky, axis=1)], axis=1)
        starts = (csum[:, run:] - csum[:, :-run]) >= run  # (B, L - run + 1): a run of `run` sky samples
        found = starts.any(axis=1)
        first = np.argmax(starts, axis=1)
        out = np.full(nb, np.nan)
        out[found] = el[first[found]] - 0.5 * step
        return out

    return SkylineProfile(az, column=column)


def boundary_distances(
    mask_or_segmentation: SkySegmentation | npt.NDArray[np.generic],
    camera: CameraModel,
    el_rad: npt.ArrayLike,
    az_rad: npt.ArrayLike,
    headings_rad: npt.ArrayLike,
    *,
    mount: CameraMount = CameraMount(),
    sky_settings: SkySettings | None = None,
) -> FloatArray:
    """Signed distances [px] of N satellites to the sky boundary (positive in sky) for K candidate headings:
    ``(K, N)``, NaN where a satellite leaves the image or the fish-eye circle. The image is segmented once
    (for a heading search: which heading puts the strong signals in the sky)."""
    el = np.atleast_1d(np.asarray(el_rad, dtype=np.float64))
    az = np.atleast_1d(np.asarray(az_rad, dtype=np.float64))
    hd = np.atleast_1d(np.asarray(headings_rad, dtype=np.float64))
    maps = _maps_from_input(
        mask_or_segmentation,
        camera,
        VisibilityMethod.DEFAULT,
        sky_settings,
        VisibilitySettings(foliage=False),
    )
    out = np.full((hd.size, el.size), np.nan)
    if maps is None or not maps.valid or el.size == 0:
        return out
    sdf = _signed_distance(maps.sky)
    # the vehicle turns about the vertical: azimuth az at heading h is azimuth az - h at heading 0, so every
    # candidate heading projects in one call
    k_el = np.broadcast_to(el[None, :], (hd.size, el.size)).ravel()
    k_az = (az[None, :] - hd[:, None]).ravel()
    pix, ok = sky_direction_to_pixel(camera, k_el, k_az, 0.0, mount)
    if maps.circle is not None:
        c = maps.circle
        with np.errstate(invalid="ignore"):
            ok &= np.hypot(pix[:, 0] - c.cx_px, pix[:, 1] - c.cy_px) <= c.radius_px
    flat = out.ravel()
    if np.any(ok):
        flat[ok] = _bilinear(sdf, maps.to_work(pix[ok])) / maps.scale
    return flat.reshape(out.shape)


def _sky_dirs_for_scale(el: FloatArray, az: FloatArray, heading_rad: float, mount: CameraMount) -> FloatArray:
    from .camera import body_to_camera, enu_to_body

    ce = np.cos(el)
    d_enu = np.stack([ce * np.sin(az), ce * np.cos(az), np.sin(el)], axis=1)
    return body_to_camera(enu_to_body(d_enu, heading_rad), mount)
