"""Sky segmentation of upward-looking fish-eye images: the paper's method and a stronger classical default.

Masks are ``uint8`` images, 255 = sky, 0 = not sky (and 0 outside the fish-eye circle).

- :func:`segment_sky_paper` re-creates the paper's processing (Bai, Wen, Hsu 2020): greyscale, adaptive
  threshold, median filter. The paper gives neither the block size nor the offset; the values in
  :class:`PaperSkySettings` are our assumptions (mean-C threshold over a block of 0.8 circle diameters with
  C = -20: sky where the grey level exceeds the regional mean by 20, so the threshold follows the slow
  brightness fall-off of the sky instead of acting as an edge detector), chosen by a coarse grid search on
  three of the shared images (IoU about 0.69 there; smaller blocks did worse).
- :func:`segment_sky` (the default) classifies every pixel with a logistic model over cheap colour, brightness
  and texture cues computed on a downscaled square crop of the fish-eye circle (sky is bright, blue or
  colourless, smooth and brighter than its surroundings; trees are green and textured; facades are warm and
  textured; the image centre is more often sky), normalised for exposure, then smooths the logit, removes
  specks and upsamples the logit, so mask boundaries are sub-pixel smooth. The weights
  (:data:`DEFAULT_SKY_WEIGHTS`) were fitted with :func:`fit_sky_classifier` on the 11 images of the shared
  ``fisheye_sky_urban`` set; leave-a-group-out numbers are in the tests and the module's report. No
  downloaded weights, no GPU.

:class:`SkySegmentation` keeps the work-resolution sky probability and a "cleanliness" confidence map (how
far the classifier is from its decision, smoothed) for the visibility confidence
(:mod:`skyfactor.perception.visibility`).

Where things live: image decoding and array validation in :mod:`skyfactor.perception.image_io`, the fish-eye
circle in :mod:`skyfactor.perception.fisheye_circle`, the classifier weights and both methods' settings in
:mod:`skyfactor.perception.sky_models`; this module segments and evaluates. Their public names are re-exported
here, so ``from skyfactor.perception.sky import load_image`` keeps working.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt

from .fisheye_circle import NO_CIRCLE_NOTE, FisheyeCircle, detect_circle, find_circle, resolve_circle
from .image_io import (
    MAX_IMAGE_PIXELS,
    SkyImageError,
    as_bgr_image,
    decode_image_bytes,
    image_size_from_header,
    load_image,
)
from .sky_models import (
    DEFAULT_SKY_WEIGHTS,
    FEATURE_NAMES,
    N_LINEAR_WEIGHTS,
    N_QUADRATIC_WEIGHTS,
    RENDERED_SKY_WEIGHTS,
    SKY_MODEL_NAMES,
    SKY_MODELS,
    PaperSkySettings,
    SkyClass,
    SkyMethod,
    SkySettings,
    sky_settings_for,
)
from .sky_net import DEFAULT_NETWORK, SkyNetwork, load_network, network_input

__all__ = [
    "DEFAULT_SKY_WEIGHTS",
    "FEATURE_NAMES",
    "MAX_IMAGE_PIXELS",
    "NO_CIRCLE_NOTE",
    "N_LINEAR_WEIGHTS",
    "N_QUADRATIC_WEIGHTS",
    "RENDERED_SKY_WEIGHTS",
    "SKY_MODELS",
    "SKY_MODEL_NAMES",
    "FisheyeCircle",
    "PaperSkySettings",
    "SkyClass",
    "SkyImageError",
    "SkyMethod",
    "SkySegmentation",
    "SkySettings",
    "class_iou",
    "decode_image_bytes",
    "detect_circle",
    "find_circle",
    "fit_sky_classifier",
    "image_size_from_header",
    "load_image",
    "segment",
    "segment_sky",
    "segment_sky_learned",
    "segment_sky_paper",
    "sky_iou",
    "sky_settings_for",
]

FloatArray = npt.NDArray[np.float64]
F32Array = npt.NDArray[np.float32]
UInt8Array = npt.NDArray[np.uint8]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class SkySegmentation:
    """Result of :func:`segment_sky`.

    Work-resolution maps cover the square ``[x0, x0 + side) x [y0, y0 + side)`` of input pixels around the
    circle (``side = 2 radius``), resized to ``work_size x work_size``; :meth:`to_work` maps pixels there.
    """

    logit_work: F32Array
    """(n, n) sky logit (log-odds) at work resolution; +inf-free, 0 = undecided, very negative outside."""
    confidence_work: F32Array
    """(n, n) cleanliness in [0, 1] at work resolution: local mean of ``|2 p_sky - 1|``."""
    circle: FisheyeCircle
    """The fish-eye circle used as region of interest [input px]."""
    shape: tuple[int, int]
    """Input image ``(height, width)``."""
    origin_px: tuple[float, float]
    """Top-left corner ``(x0, y0)`` of the work square in input pixel-edge coordinates (``x + 0.5``)."""
    scale: float
    """Work pixels per input pixel."""
    valid: bool = True
    """False when the image could not be segmented meaningfully (see ``reason``); the mask is then all 0."""
    reason: str = ""
    """Empty when valid; otherwise what was wrong (e.g. 'too_dark')."""
    method: SkyMethod = SkyMethod.DEFAULT
    """Which method produced it."""
    decision_logit: float = 0.0
    """Logit threshold of the sky decision."""
    notes: tuple[str, ...] = field(default_factory=tuple)
    """Non-fatal remarks (e.g. 'greyscale input: no colour cues')."""
    class_prob_work: F32Array | None = None
    """(n, n, 3) probabilities of :class:`SkyClass` (sky, vegetation, building) at work resolution from a
    three-class method (``learned``); None for the binary methods (see :attr:`class_probabilities_work`)."""

    @property
    def vegetation_known(self) -> bool:
        """True when the method tells vegetation from buildings (a three-class method)."""
        return self.class_prob_work is not None

    @property
    def vegetation_prob_work(self) -> F32Array | None:
        """(n, n) vegetation probability at work resolution from a three-class method, else None."""
        return None if self.class_prob_work is None else self.class_prob_work[:, :, 1]

    @cached_property
    def class_probabilities_work(self) -> F32Array:
        """(n, n, 3) probabilities of (sky, vegetation, building); for a binary method ``(p, 0, 1 - p)``.

        Sums to 1 per pixel. Outside the circle (and for an invalid segmentation) it is ``(0, 0, 1)``.
        """
        if self.class_prob_work is not None:
            return self.class_prob_work
        p = self.prob_sky_work
        return np.ascontiguousarray(np.stack([p, np.zeros_like(p), 1.0 - p], axis=2), np.float32)

    @cached_property
    def class_map_work(self) -> UInt8Array:
        """(n, n) uint8 :class:`SkyClass` codes at work resolution: sky where :attr:`mask_work` is sky,
        otherwise vegetation or building, whichever is more probable (building for a binary method)."""
        sky = self.logit_work > self.decision_logit
        if self.class_prob_work is None:
            return np.where(sky, int(SkyClass.SKY), int(SkyClass.BUILDING)).astype(np.uint8)
        veg = self.class_prob_work[:, :, 1] > self.class_prob_work[:, :, 2]
        rest = np.where(veg, int(SkyClass.VEGETATION), int(SkyClass.BUILDING))
        return np.where(sky, int(SkyClass.SKY), rest).astype(np.uint8)

    @cached_property
    def class_mask(self) -> UInt8Array:
        """(H, W) uint8 at input resolution in the datasets' convention: 255 sky, 128 vegetation, 0 building /
        not sky and outside the circle. Its sky pixels are exactly those of :attr:`mask`."""
        sky = self.mask
        if self.class_prob_work is None or not self.valid:
            return sky
        veg_logit = np.log(
            np.maximum(self.class_prob_work[:, :, 1], 1e-12)
            / np.maximum(self.class_prob_work[:, :, 2], 1e-12)
        ).astype(np.float32)
        veg = self._to_input(veg_logit, -30.0) > 0.0
        return np.where(sky > 0, 255, np.where(veg & self.circle.mask(*self.shape), 128, 0)).astype(np.uint8)

    def _to_input(self, work: F32Array, border: float) -> F32Array:
        """A work-resolution float map resampled (bilinearly) to the input image."""
        import cv2

        h, w = self.shape
        # affine from input pixel centres to work pixel centres: u = (x - x0 + 0.5) * s - 0.5
        s = self.scale
        x0, y0 = self.origin_px
        m = np.array([[s, 0.0, (0.5 - x0) * s - 0.5], [0.0, s, (0.5 - y0) * s - 0.5]])
        return np.asarray(
            cv2.warpAffine(
                work,
                m,
                (w, h),
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=border,
            ),
            np.float32,
        )

    @cached_property
    def mask_work(self) -> UInt8Array:
        """(n, n) uint8 mask at work resolution, 255 = sky."""
        return np.where(self.logit_work > self.decision_logit, 255, 0).astype(np.uint8)

    @cached_property
    def prob_sky_work(self) -> F32Array:
        """(n, n) sky probability at work resolution."""
        return np.asarray(1.0 / (1.0 + np.exp(-np.clip(self.logit_work, -30, 30))), dtype=np.float32)

    @cached_property
    def mask(self) -> UInt8Array:
        """(H, W) uint8 mask at input resolution, 255 = sky, 0 = not sky and outside the circle."""
        h, w = self.shape
        if not self.valid:
            return np.zeros((h, w), np.uint8)
        full = self._to_input(self.logit_work, -30.0)
        out = np.where(full > self.decision_logit, 255, 0).astype(np.uint8)
        out[~self.circle.mask(h, w)] = 0
        return out

    def to_work(self, pixels_xy: npt.ArrayLike) -> FloatArray:
        """Work-resolution coordinates ``(N, 2)`` of input pixels ``(N, 2)`` (pixel centres at integers)."""
        p = np.atleast_2d(np.asarray(pixels_xy, dtype=np.float64))
        o = np.asarray(self.origin_px)
        return np.asarray((p - o + 0.5) * self.scale - 0.5)


# --------------------------------------------------------------------------------------------- features
def _odd(x: float, minimum: int = 3) -> int:
    k = max(minimum, round(x))
    return k if k % 2 == 1 else k + 1


def _work_square(
    img: UInt8Array, circle: FisheyeCircle, n: int
) -> tuple[UInt8Array, tuple[float, float], float]:
    """The circle's bounding square resized to ``n x n`` (black where it leaves the image)."""
    import cv2

    side = 2.0 * circle.radius_px
    x0 = circle.cx_px + 0.5 - circle.radius_px
    y0 = circle.cy_px + 0.5 - circle.radius_px
    s = n / side
    h, w = img.shape[:2]
    # area-downscale the whole image first (anti-aliasing), then crop/pad with an affine warp
    if s < 0.75:
        sw, sh = max(1, round(w * s)), max(1, round(h * s))
        small = cv2.resize(img, (sw, sh), interpolation=cv2.INTER_AREA)
        sx, sy = sw / w, sh / h
    else:
        small, sx, sy = img, 1.0, 1.0
    # work pixel centre u maps to input x = (u + 0.5) / s + x0 - 0.5, i.e. small pixel (x + 0.5) * sx - 0.5
    a = np.array(
        [
            [sx / s, 0.0, (0.5 / s + x0 - 0.5 + 0.5) * sx - 0.5],
            [0.0, sy / s, (0.5 / s + y0 - 0.5 + 0.5) * sy - 0.5],
        ]
    )
    work = cv2.warpAffine(
        small, a, (n, n), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT
    )
    return np.asarray(work, np.uint8), (x0, y0), s


def _features(work: UInt8Array, settings: SkySettings) -> tuple[list[F32Array], BoolArray, float]:
    """Feature maps (F-1 of (n, n)) without the bias, the in-circle mask and the exposure reference grey."""
    import cv2

    n = work.shape[0]
    yy, xx = np.ogrid[0:n, 0:n]
    c = (n - 1) / 2.0
    rr = (np.sqrt((xx - c) ** 2 + (yy - c) ** 2) / (n / 2.0)).astype(np.float32)
    inside = rr <= 1.0
    f = work.astype(np.float32)
    grey = cv2.cvtColor(work, cv2.COLOR_BGR2GRAY)
    hist = np.bincount(grey[rr <= 0.95].ravel(), minlength=256)
    cdf = np.cumsum(hist)
    ref = float(np.searchsorted(cdf, cdf[-1] * settings.exposure_percentile / 100.0)) if cdf[-1] else 0.0
    gain = 200.0 / max(ref, 1.0)
    f *= gain
    b, g, r = f[:, :, 0], f[:, :, 1], f[:, :, 2]
    gr = 0.114 * b + 0.587 * g + 0.299 * r
    mx = np.maximum(np.maximum(b, g), r)
    mn = np.minimum(np.minimum(b, g), r)
    k1 = _odd(settings.texture_window_frac * n)
    k2 = _odd(settings.regional_window_frac * n)
    mu = cv2.blur(gr, (k1, k1))
    sd = np.sqrt(np.maximum(cv2.blur(gr * gr, (k1, k1)) - mu * mu, 0.0))
    mu2 = cv2.blur(gr, (k2, k2))
    feats = [
        gr / 255.0,
        (b - r) / 50.0,
        (mx - mn) / (mx + 1.0),
        (g - r) / 30.0,
        (g - b) / 30.0,
        sd / 20.0,
        rr,
        mu2 / 255.0,
        (gr - mu2) / 30.0,
    ]
    return feats, np.asarray(inside), ref


def _pairs(n_feat: int) -> list[tuple[int, int]]:
    return [(i, j) for i in range(n_feat) for j in range(i, n_feat)]


def _logit(feats: list[F32Array], weights: Sequence[float]) -> F32Array:
    """``w . features (+ w2 . pairwise products) + bias`` without materialising the feature stack."""
    z = np.full(feats[0].shape, weights[-1], np.float32)
    nf = len(feats)
    for f, wk in zip(feats, weights[:nf], strict=True):
        z += np.float32(wk) * f
    if len(weights) == N_QUADRATIC_WEIGHTS:
        for (i, j), wk in zip(_pairs(nf), weights[nf:-1], strict=True):
            z += np.float32(wk) * (feats[i] * feats[j])
    return z


def _remove_specks(sky: BoolArray, inside: BoolArray, min_area_px: int) -> BoolArray:
    import cv2

    if min_area_px <= 1:
        return sky
    out = sky.copy()
    for value in (True, False):
        region = (out == value) & inside
        n, labels, stats, _ = cv2.connectedComponentsWithStats(region.astype(np.uint8), connectivity=8)
        small = stats[:, cv2.CC_STAT_AREA] < min_area_px
        small[0] = False
        if np.any(small):
            out[small[labels]] = not value
        del n
    return out


def _fill_clouds(sky: BoolArray, inside: BoolArray, grey: F32Array, settings: SkySettings) -> BoolArray:
    """Not-sky components that float in the sky (do not touch the horizon ring) and are bright become sky."""
    import cv2

    n = sky.shape[0]
    not_sky = inside & ~sky
    if not np.any(sky & inside) or not np.any(not_sky):
        return sky
    count, labels = cv2.connectedComponents(not_sky.astype(np.uint8), connectivity=8)
    yy, xx = np.ogrid[0:n, 0:n]
    c = (n - 1) / 2.0
    rr = np.sqrt((xx - c) ** 2 + (yy - c) ** 2) / (n / 2.0)
    ring = inside & (rr >= 1.0 - settings.horizon_ring_frac)
    touching = np.zeros(count, dtype=bool)
    touching[np.unique(labels[ring & not_sky])] = True
    touching[0] = True  # background label
    sums = np.bincount(labels.ravel(), weights=grey.ravel().astype(np.float64), minlength=count)
    sizes = np.bincount(labels.ravel(), minlength=count)
    mean = sums / np.maximum(sizes, 1)
    sky_grey = float(np.median(grey[sky & inside]))
    cloud = ~touching & (mean >= settings.cloud_grey_ratio * sky_grey)
    if not np.any(cloud):
        return sky
    return np.asarray(sky | cloud[labels])


# ----------------------------------------------------------------------------------------------- methods
def segment_sky(
    image: npt.ArrayLike,
    settings: SkySettings = SkySettings(),
    circle: FisheyeCircle | float | None = None,
) -> SkySegmentation:
    """Segment the sky of a fish-eye image (BGR uint8 ``(H, W, 3)``, greyscale accepted).

    ``circle`` is the region of interest: a :class:`FisheyeCircle`, a radius [px] (centred circle), or None to
    detect it (:func:`detect_circle`). Raises :class:`SkyImageError` for unusable arrays; an all-dark image
    gives ``valid=False, reason='too_dark'``. With ``settings.network`` set this is
    :func:`segment_sky_learned`.
    """
    import cv2

    if settings.network:
        return segment_sky_learned(image, settings.network, circle, settings)
    img, notes = as_bgr_image(image)
    h, w = img.shape[:2]
    circ = resolve_circle(img, circle, notes)
    if not circ.radius_px > 4.0:
        raise SkyImageError(f"the fish-eye circle radius {circ.radius_px!r} px is too small")
    if len(settings.weights) not in (N_LINEAR_WEIGHTS, N_QUADRATIC_WEIGHTS):
        raise SkyImageError(
            f"SkySettings.weights has {len(settings.weights)} values; expected {N_LINEAR_WEIGHTS} (linear in "
            f"{', '.join(FEATURE_NAMES)}) or {N_QUADRATIC_WEIGHTS} (those, their pairwise products, bias)"
        )
    n = int(settings.work_size_px)
    work, origin, s = _work_square(img, circ, n)
    feats, inside, ref = _features(work, settings)
    logit = _logit(feats, settings.weights)
    sigma = settings.smooth_sigma_frac * n
    if sigma > 0.3:
        logit = np.asarray(cv2.GaussianBlur(logit, (0, 0), sigma), np.float32)
    sky = logit > settings.decision_logit
    min_area = int(settings.min_component_frac * math.pi * (n / 2.0) ** 2)
    cleaned = _remove_specks(sky, inside, min_area)
    if settings.cloud_grey_ratio > 0.0:
        cleaned = _fill_clouds(cleaned, inside, feats[0], settings)
    flipped = cleaned != sky
    if np.any(flipped):  # push flipped specks just across the decision so the mask and logit agree
        logit = np.where(flipped, np.where(cleaned, 0.25, -0.25) + settings.decision_logit, logit)
    logit = np.where(inside, logit, -30.0).astype(np.float32)
    p = 1.0 / (1.0 + np.exp(-np.clip(logit, -30.0, 30.0)))
    k = _odd(settings.confidence_window_frac * n)
    conf = cv2.blur(np.abs(2.0 * p - 1.0).astype(np.float32), (k, k))
    valid, reason = True, ""
    if ref < settings.dark_grey_level:
        valid, reason = False, "too_dark"
        logit = np.full_like(logit, -30.0)
        conf = np.zeros_like(conf)
    return SkySegmentation(
        logit_work=np.ascontiguousarray(logit, np.float32),
        confidence_work=np.ascontiguousarray(conf, np.float32),
        circle=circ,
        shape=(h, w),
        origin_px=origin,
        scale=s,
        valid=valid,
        reason=reason,
        method=SkyMethod.DEFAULT,
        decision_logit=settings.decision_logit,
        notes=tuple(notes),
    )


def _reduced_work_square(
    img: UInt8Array, circle: FisheyeCircle, n: int
) -> tuple[UInt8Array, tuple[float, float], float]:
    """:func:`_work_square` after an exact 2^k area reduction of a large image (OpenCV's fast integer path).

    Averaging 2^k x 2^k blocks first and then area-resampling is the same anti-aliasing as one area resize,
    a few times faster; origin and scale are returned in the coordinates of ``img``.
    """
    import cv2

    k = 1
    while 2.0 * circle.radius_px / (2 * k) >= 2.0 * n and min(img.shape[:2]) // (2 * k) >= 16:
        k *= 2
    if k == 1:
        return _work_square(img, circle, n)
    h, w = img.shape[:2]
    hk, wk = h // k, w // k
    small = cv2.resize(img[: hk * k, : wk * k], (wk, hk), interpolation=cv2.INTER_AREA)
    c = FisheyeCircle((circle.cx_px + 0.5) / k - 0.5, (circle.cy_px + 0.5) / k - 0.5, circle.radius_px / k)
    work, (x0, y0), s = _work_square(np.asarray(small, np.uint8), c, n)
    return work, (x0 * k, y0 * k), s / k


def segment_sky_learned(
    image: npt.ArrayLike,
    network: SkyNetwork | str = DEFAULT_NETWORK,
    circle: FisheyeCircle | float | None = None,
    settings: SkySettings = SkySettings(),
) -> SkySegmentation:
    """Three-class segmentation (sky / vegetation / building) by the packaged network (:mod:`.sky_net`).

    The circle's bounding square is resized to the network's input (``network.spec.input_size_px``, 160 px for
    ``sky_unet``), the ``n/2`` logits are upsampled bilinearly to that work square, and the sky logit is
    ``l_sky - log(exp l_veg + exp l_bld)``, so the sky decision is ``p_sky > 0.5``. Confidence and the
    ``too_dark`` check are as in :func:`segment_sky` (``confidence_window_frac``, ``dark_grey_level``).
    ``network`` is a loaded :class:`SkyNetwork` or the name of a packaged one.
    """
    import cv2

    img, notes = as_bgr_image(image)
    h, w = img.shape[:2]
    circ = resolve_circle(img, circle, notes)
    if not circ.radius_px > 4.0:
        raise SkyImageError(f"the fish-eye circle radius {circ.radius_px!r} px is too small")
    net = load_network(network) if isinstance(network, str) else network
    n = net.spec.input_size_px
    work, origin, s = _reduced_work_square(img, circ, n)
    x = network_input(work)
    low = net.logits(x)  # (3, n/2, n/2)
    lg = cv2.resize(np.ascontiguousarray(np.moveaxis(low, 0, 2)), (n, n), interpolation=cv2.INTER_LINEAR)
    lg = np.asarray(lg, np.float32)
    top = lg.max(axis=2, keepdims=True)
    e = np.exp(lg - top)
    prob = e / e.sum(axis=2, keepdims=True)
    rest = np.logaddexp(lg[:, :, 1], lg[:, :, 2])
    logit = np.clip(lg[:, :, 0] - rest, -30.0, 30.0)
    inside = x[0, 3] <= 1.0
    logit = np.where(inside, logit, -30.0).astype(np.float32)
    prob[~inside] = (0.0, 0.0, 1.0)
    p = prob[:, :, 0]
    k = _odd(settings.confidence_window_frac * n)
    conf = cv2.blur(np.abs(2.0 * p - 1.0).astype(np.float32), (k, k))
    grey = cv2.cvtColor(work, cv2.COLOR_BGR2GRAY)[x[0, 3] <= 0.95]
    ref = float(np.percentile(grey, settings.exposure_percentile)) if grey.size else 0.0
    valid, reason = True, ""
    if ref < settings.dark_grey_level:
        valid, reason = False, "too_dark"
        logit = np.full_like(logit, -30.0)
        conf = np.zeros_like(conf)
        prob = np.zeros_like(prob)
        prob[:, :, 2] = 1.0
    return SkySegmentation(
        logit_work=np.ascontiguousarray(logit, np.float32),
        confidence_work=np.ascontiguousarray(conf, np.float32),
        circle=circ,
        shape=(h, w),
        origin_px=origin,
        scale=s,
        valid=valid,
        reason=reason,
        method=SkyMethod.LEARNED,
        decision_logit=0.0,
        notes=tuple(notes),
        class_prob_work=np.ascontiguousarray(prob, np.float32),
    )


def segment_sky_paper(
    image: npt.ArrayLike,
    settings: PaperSkySettings = PaperSkySettings(),
    circle: FisheyeCircle | float | None = None,
) -> UInt8Array:
    """The paper's sky mask: greyscale -> ``cv2.adaptiveThreshold`` (binary, sky bright) -> median filter.

    Returns ``(H, W)`` uint8, 255 = sky, 0 = not sky (0 outside the circle, detected when ``circle`` is None).
    """
    import cv2

    img, _ = as_bgr_image(image)
    h, w = img.shape[:2]
    circ = resolve_circle(img, circle)
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    inside = circ.mask(h, w)
    grey = np.where(inside, grey, 0).astype(np.uint8)  # outside the circle is not sky (white there otherwise)
    diameter = 2.0 * circ.radius_px
    block = _odd(settings.block_frac * diameter)
    method = cv2.ADAPTIVE_THRESH_GAUSSIAN_C if settings.gaussian else cv2.ADAPTIVE_THRESH_MEAN_C
    binary = cv2.adaptiveThreshold(grey, 255, method, cv2.THRESH_BINARY, block, settings.offset_c)
    binary = cv2.medianBlur(binary, min(_odd(settings.median_ksize_frac * diameter), 255))
    binary[~inside] = 0
    return np.asarray(binary, np.uint8)


def segment(
    image: npt.ArrayLike,
    method: SkyMethod | str = SkyMethod.DEFAULT,
    circle: FisheyeCircle | float | None = None,
    settings: SkySettings | None = None,
    paper_settings: PaperSkySettings | None = None,
) -> UInt8Array:
    """Input-resolution mask (255 = sky; the learned method also 128 = vegetation) by any method."""
    m = SkyMethod(method)
    if m is SkyMethod.PAPER:
        return segment_sky_paper(image, paper_settings or PaperSkySettings(), circle)
    if m is SkyMethod.LEARNED:
        return segment_sky_learned(image, DEFAULT_NETWORK, circle, settings or SkySettings()).class_mask
    return segment_sky(image, settings or SkySettings(), circle).mask


# ------------------------------------------------------------------------------------------ evaluation
def sky_iou(pred_mask: npt.ArrayLike, truth_mask: npt.ArrayLike, circle: FisheyeCircle) -> float:
    """Intersection over union of the sky class counted only inside ``circle``.

    Sky is a grey value above 191, so binary masks (255 / 0) and three-class masks (255 sky, 128 vegetation,
    0 building) are both read right: vegetation is not sky.
    """
    pred = np.asarray(pred_mask) > 191
    truth = np.asarray(truth_mask) > 191
    if pred.shape != truth.shape:
        raise SkyImageError(f"mask shapes differ: {pred.shape} vs {truth.shape}")
    inside = circle.mask(*pred.shape[:2])
    union = int(np.count_nonzero((pred | truth) & inside))
    return 1.0 if union == 0 else int(np.count_nonzero(pred & truth & inside)) / union


def class_iou(
    pred_mask: npt.ArrayLike, truth_mask: npt.ArrayLike, circle: FisheyeCircle
) -> tuple[float, float, float]:
    """IoU of (sky, vegetation, building) between two three-class masks (255 / 128 / 0), inside ``circle``.

    Grey values are read as the nearest of 255, 128 and 0. A class absent from both masks scores 1.
    """
    pred = np.asarray(pred_mask, np.float64)
    truth = np.asarray(truth_mask, np.float64)
    if pred.shape != truth.shape:
        raise SkyImageError(f"mask shapes differ: {pred.shape} vs {truth.shape}")
    inside = circle.mask(*pred.shape[:2])

    def classes(m: FloatArray) -> npt.NDArray[np.intp]:
        return np.where(m > 191, 0, np.where(m >= 64, 1, 2))

    cp, ct = classes(pred)[inside], classes(truth)[inside]
    out = []
    for k in range(3):
        union = int(np.count_nonzero((cp == k) | (ct == k)))
        out.append(1.0 if union == 0 else int(np.count_nonzero((cp == k) & (ct == k))) / union)
    return out[0], out[1], out[2]


def fit_sky_classifier(
    images: Sequence[npt.ArrayLike],
    masks: Sequence[npt.ArrayLike],
    settings: SkySettings = SkySettings(),
    circles: Sequence[FisheyeCircle | None] | None = None,
    max_samples: int = 200_000,
    l2: float = 1e-4,
    seed: int = 0,
    quadratic: bool = False,
) -> tuple[float, ...]:
    """Fit the default classifier's logistic weights (:data:`FEATURE_NAMES` order) on labelled images.

    Minimises ``mean(log(1 + exp(-y z))) + l2 |w|^2`` with ``z = w . features`` over at most ``max_samples``
    in-circle work pixels drawn at random (``seed``); masks are 255 = sky (128 = vegetation is not sky).
    ``quadratic`` adds the pairwise products of the features (:data:`N_QUADRATIC_WEIGHTS` weights); they are
    fitted on standardised features and the scaling is folded back into the returned weights.
    """
    from scipy.optimize import minimize

    xs, ys = [], []
    n = settings.work_size_px
    for k, (image, truth) in enumerate(zip(images, masks, strict=True)):
        img, _ = as_bgr_image(image)
        c = circles[k] if circles is not None else None
        circ = c if c is not None else detect_circle(img)
        work, _, _ = _work_square(img, circ, n)
        feats, inside, _ = _features(work, settings)
        t = (np.asarray(truth) > 191).astype(np.uint8)
        if t.ndim == 3:
            t = t[:, :, 0]
        tw, _, _ = _work_square(np.repeat(t[:, :, None] * 255, 3, axis=2), circ, n)
        xs.append(np.stack([f[inside] for f in feats], axis=1))
        ys.append(tw[:, :, 0][inside] > 127)
    x = np.vstack(xs).astype(np.float64)
    y = np.concatenate(ys).astype(np.float64)
    rng = np.random.default_rng(seed)
    if len(y) > max_samples:
        sel = rng.choice(len(y), max_samples, replace=False)
        x, y = x[sel], y[sel]
    nf = x.shape[1]
    if quadratic:
        x = np.hstack([x, np.stack([x[:, i] * x[:, j] for i, j in _pairs(nf)], axis=1)])
    mu = x.mean(axis=0) if quadratic else np.zeros(x.shape[1])
    sd = (x.std(axis=0) + 1e-9) if quadratic else np.ones(x.shape[1])
    xb = np.hstack([(x - mu) / sd, np.ones((len(y), 1))])

    def loss(wv: FloatArray) -> tuple[float, FloatArray]:
        z = xb @ wv
        p = 1.0 / (1.0 + np.exp(-z))
        val = float(np.mean(np.logaddexp(0.0, z) - y * z) + l2 * wv @ wv)
        return val, np.asarray(xb.T @ (p - y) / len(y) + 2.0 * l2 * wv)

    res = minimize(loss, np.zeros(xb.shape[1]), jac=True, method="L-BFGS-B")
    w = res.x[:-1] / sd
    b = float(res.x[-1] - np.sum(w * mu))
    return tuple(round(float(v), 6 if quadratic else 4) for v in (*w, b))
