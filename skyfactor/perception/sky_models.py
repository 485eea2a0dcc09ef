"""The sky classifier's models and the settings of both segmentation methods.

A model is a tuple of logistic weights over the pixel features named in :data:`FEATURE_NAMES` (linear, or
quadratic with the pairwise products); :data:`SKY_MODELS` names the fitted ones, chosen per camera.
:class:`SkySettings` and :class:`PaperSkySettings` are the typed settings of
:func:`skyfactor.perception.sky.segment_sky` and :func:`skyfactor.perception.sky.segment_sky_paper`.
:class:`SkyClass` is the per-pixel class vocabulary of the three-class output. Pure data: nothing here imports
numpy or OpenCV.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, StrEnum

from ..errors import ConfigError

__all__ = [
    "DEFAULT_SKY_WEIGHTS",
    "FEATURE_NAMES",
    "N_LINEAR_WEIGHTS",
    "N_QUADRATIC_WEIGHTS",
    "RENDERED_SKY_WEIGHTS",
    "SKY_MODELS",
    "SKY_MODEL_NAMES",
    "PaperSkySettings",
    "SkyClass",
    "SkyMethod",
    "SkySettings",
    "sky_settings_for",
]


class SkyMethod(StrEnum):
    """Sky segmentation methods."""

    DEFAULT = "default"
    """Logistic pixel classifier on colour, brightness and texture cues (:func:`segment_sky`)."""
    PAPER = "paper"
    """Greyscale, adaptive threshold, median filter (:func:`segment_sky_paper`)."""
    LEARNED = "learned"
    """The packaged three-class network (:func:`segment_sky_learned`, :mod:`skyfactor.perception.sky_net`)."""


class SkyClass(IntEnum):
    """Per-pixel classes of :attr:`SkySegmentation.class_map_work`; the integer is the stored code."""

    SKY = 0
    """Open sky (clouds included)."""
    VEGETATION = 1
    """Trees and other foliage: a signal through it is attenuated, not blocked."""
    BUILDING = 2
    """Everything else that is not sky (buildings, poles, vehicles, the lens rim, outside the circle)."""

    @property
    def mask_value(self) -> int:
        """Grey value in the datasets' masks: 255 sky, 128 vegetation, 0 building / not sky."""
        return (255, 128, 0)[int(self)]


FEATURE_NAMES: tuple[str, ...] = (
    "grey",
    "blue_minus_red",
    "saturation",
    "green_minus_red",
    "green_minus_blue",
    "local_std",
    "radius",
    "grey_regional_mean",
    "grey_minus_regional",
    "bias",
)
"""Names of the pixel features of the default classifier, in weight order (the last is the constant)."""

DEFAULT_SKY_WEIGHTS: tuple[float, ...] = (
    7.4239,
    2.7395,
    -4.7657,
    -0.0028,
    -4.5686,
    -0.7685,
    -3.9034,
    7.2039,
    1.8692,
    -4.4586,
)
"""Logistic weights of :data:`FEATURE_NAMES` (fitted on ``fisheye_sky_urban`` at 256 px, seed 0)."""

N_LINEAR_WEIGHTS = len(FEATURE_NAMES)
"""Weights of a linear classifier: one per pixel feature (bias included in :data:`FEATURE_NAMES`)."""
N_QUADRATIC_WEIGHTS = (len(FEATURE_NAMES) - 1) * (len(FEATURE_NAMES) + 2) // 2 + 1
"""Weights of a quadratic classifier: the features, their pairwise products ``f_i f_j`` (``i <= j``, row by
row), and the bias."""

RENDERED_SKY_WEIGHTS: tuple[float, ...] = (
    -0.944539,
    -0.898591,
    -5.00508,
    -0.833208,
    0.839036,
    0.179004,
    2.826698,
    0.015101,
    -1.102547,
    6.102961,
    1.103654,
    -2.553986,
    1.035872,
    -1.322496,
    0.281088,
    1.788873,
    6.382266,
    1.670622,
    0.674273,
    -0.674307,
    0.295164,
    -1.037922,
    -0.065701,
    -0.228475,
    1.085208,
    1.149001,
    -1.623819,
    0.209818,
    1.35663,
    1.930349,
    -1.156256,
    -2.749722,
    0.651176,
    0.22958,
    -0.301006,
    0.132016,
    -0.277421,
    1.045303,
    0.579896,
    1.566249,
    0.175324,
    0.099208,
    -1.274916,
    -1.531046,
    -0.046347,
    0.744717,
    0.311614,
    0.035934,
    2.585456,
    4.109028,
    -0.876379,
    6.305339,
    2.186512,
    -0.113145,
    -16.256558,
)
"""Quadratic logistic weights (:data:`N_QUADRATIC_WEIGHTS`) for skyfactor's rendered canyons
(``scripts/fit_rendered_sky.py`` with its defaults: 16 frames of each built-in canyon of seed 9001, held-out
sky IoU 0.974 / 0.982 on seed 9002; fitted before the canyons' layouts were retuned, on which the same weights
score 0.975 / 0.978, so they were kept rather than refitted). Their
glass and window facades mirror the sky, so colour alone says little there; brightness relative to the
exposure reference and its interplay with saturation and texture carry the decision."""

SKY_MODELS: dict[str, tuple[float, ...]] = {"urban": DEFAULT_SKY_WEIGHTS, "rendered": RENDERED_SKY_WEIGHTS}
"""Named classifier weights, chosen per camera (``[camera] sky_model`` of a dataset; like an intrinsic
calibration, a colour classifier belongs to a camera and its scenes). ``urban`` (default): real urban fish-eye
images; ``rendered``: skyfactor's simulator."""


LEARNED_SKY_MODEL = "learned"
"""Name of the packaged network among the sky models (``[camera] sky_model = "learned"``)."""
SKY_MODEL_NAMES: tuple[str, ...] = (*SKY_MODELS, LEARNED_SKY_MODEL)
"""Every name :func:`sky_settings_for` accepts: the logistic :data:`SKY_MODELS` and ``learned`` (the
three-class network of :mod:`skyfactor.perception.sky_net`, trained on real urban fish-eye images)."""


def sky_settings_for(model: str) -> SkySettings:
    """:class:`SkySettings` of the named sky model (:data:`SKY_MODEL_NAMES`; ConfigError if unknown)."""
    if model == LEARNED_SKY_MODEL:
        return SkySettings(network="sky_unet")
    if model not in SKY_MODELS:
        raise ConfigError(f"unknown sky model {model!r}; known: {', '.join(sorted(SKY_MODEL_NAMES))}")
    return SkySettings(weights=SKY_MODELS[model])


@dataclass(frozen=True)
class SkySettings:
    """Settings of the default segmentation :func:`segment_sky`."""

    work_size_px: int = 256
    """Side [px] of the square work image the circle's bounding square is resized to (speed vs detail)."""
    weights: tuple[float, ...] = DEFAULT_SKY_WEIGHTS
    """Logistic weights, one per entry of :data:`FEATURE_NAMES`."""
    texture_window_frac: float = 0.022
    """Side of the local standard-deviation window as a fraction of the circle diameter."""
    regional_window_frac: float = 0.065
    """Side of the regional-mean window as a fraction of the circle diameter."""
    exposure_percentile: float = 95.0
    """Grey percentile inside the circle that exposure normalisation maps to 200 (of 255)."""
    smooth_sigma_frac: float = 0.002
    """Gaussian smoothing of the logit, sigma as a fraction of the circle diameter (0: none)."""
    min_component_frac: float = 2e-4
    """Sky or non-sky specks smaller than this fraction of the circle area are flipped."""
    decision_logit: float = 0.0
    """Pixels with logit above this are sky (0 = probability 0.5)."""
    confidence_window_frac: float = 0.02
    """Window (fraction of the circle diameter) over which the cleanliness map is averaged."""
    dark_grey_level: float = 12.0
    """An image whose exposure-reference grey level is below this is flagged invalid (too dark)."""
    cloud_grey_ratio: float = 0.85
    """A not-sky region that does not reach the edge of the fish-eye circle (buildings, trees and vehicles
    rise from the horizon; clouds float) and whose mean grey level is at least this fraction of the sky's
    median grey is a cloud and becomes sky (0: off)."""
    horizon_ring_frac: float = 0.03
    """Width of the ring inside the circle edge, as a fraction of the radius, that counts as the horizon."""
    network: str = ""
    """Name of a packaged network (``sky_unet``) to segment with instead of the logistic ``weights``; empty:
    the logistic classifier. The network fixes its own work resolution (``work_size_px`` is then unused) and
    the cleanup settings above do not apply; ``confidence_window_frac`` and ``dark_grey_level`` do."""


@dataclass(frozen=True)
class PaperSkySettings:
    """Settings of the paper's method (greyscale -> adaptive threshold -> median filter)."""

    block_frac: float = 0.8
    """Adaptive-threshold block side as a fraction of the circle diameter (rounded to an odd number)."""
    offset_c: float = -20.0
    """``C`` of ``cv2.adaptiveThreshold``: sky if ``grey > local_mean - C``."""
    gaussian: bool = False
    """Use a Gaussian-weighted local mean instead of the box mean."""
    median_ksize_frac: float = 0.01
    """Median filter size as a fraction of the circle diameter (rounded to an odd number >= 3)."""
