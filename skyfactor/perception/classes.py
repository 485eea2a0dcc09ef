"""The visibility vocabulary: the class of a satellite and, for an undecided one, the reason.

Perception defines it; estimation and experiments import it (this module imports nothing heavy, so the WLS
path and the CLI can use it for free). The integer codes of :class:`Visibility` are what per-record arrays
(``Perception.cls``, ``VisibilityCall.cls``) store; nothing else spells them out. Per-record reasons are stored
as the string values of :class:`UnknownReason` (``''`` for a decided class), with an optional detail beside
them; :func:`reason_text` joins the two the way the ``skyfactor visibility`` CSV writes them.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum

import numpy as np
import numpy.typing as npt

__all__ = ["UnknownReason", "Visibility", "VisibilityMethod", "class_labels", "reason_text"]


class Visibility(IntEnum):
    """Visibility class of a satellite; the integer is the code stored in per-record ``int8`` arrays.

    ``FOLIAGE`` (code 3) is a direction through vegetation: leaves attenuate and scatter the signal, they
    rarely reflect it, so it is neither clean LOS nor NLOS; the estimators use it as LOS with the inflated
    noise of :func:`skyfactor.factors.noise.foliage_variance_m2`.
    """

    LOS = 0
    """Line of sight: the satellite direction is in the sky."""
    NLOS = 1
    """Not line of sight: the direction is behind an obstacle (the signal, if any, is reflected)."""
    UNKNOWN = 2
    """Cannot tell; an :class:`UnknownReason` says why."""
    FOLIAGE = 3
    """Through vegetation: the direction is on a tree canopy (received attenuated, used as LOS with more noise)."""

    @property
    def label(self) -> str:
        """The name in CSV files and ARCHITECTURE.md: ``los``, ``nlos``, ``unknown``, ``foliage``."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> Visibility:
        """The class named ``label`` (as :attr:`label` writes it; case-insensitive)."""
        try:
            return cls[label.strip().upper()]
        except KeyError:
            names = ", ".join(v.label for v in cls)
            raise ValueError(f"unknown visibility class {label!r}; choose from {names}") from None


class VisibilityMethod(StrEnum):
    """Classification rules of :func:`skyfactor.perception.visibility.classify_satellites`."""

    DEFAULT = "default"
    """Side of the boundary at the exact pixel (signed distance field)."""
    PAPER = "paper"
    """The paper's Algorithm 1: 5 px ray march, disc mean of the obstacle image against V_threshold."""


class UnknownReason(StrEnum):
    """Why a satellite's class is :attr:`Visibility.UNKNOWN` (``NONE`` when it is decided).

    The values are the start of the ``reason`` column of ``skyfactor visibility``'s CSV; a detail may follow
    in brackets (:func:`reason_text`). Listed in the order they are tested: the record itself, the sensors of
    the epoch (image, then heading), then the camera.
    """

    NONE = ""
    """The class is decided: no reason."""
    UNUSABLE = "unusable record"
    """No pseudorange, no ephemeris or an unhealthy satellite (the measurement table's ``sv_reason``)."""
    NO_REFERENCE = "no reference position"
    """No reference position up to this epoch, or the satellite position is not finite: no direction."""
    BELOW_MASK = "below elevation mask"
    """Elevation below the estimators' elevation mask at the reference position."""
    BELOW_HORIZON = "below the camera horizon"
    """Elevation below the classifier's ``min_elevation_rad``."""
    NO_SENSORS = "no sensors"
    """The dataset has no sensor bag (GNSS only)."""
    NO_CAMERA = "no camera model"
    """The dataset has a bag but no camera model."""
    NO_BAG = "sensor bag unreadable"
    """The bag could not be opened."""
    NO_IMAGE_TOPIC = "no image topic in the bag"
    """The bag has no image topic."""
    NO_IMAGE = "no image at this epoch"
    """No image message within the tolerance of the epoch."""
    IMAGE_CORRUPT = "image corrupt"
    """The matched image could not be decoded or classified."""
    NO_HEADING_TOPIC = "no IMU topic in the bag"
    """The bag has no IMU topic."""
    HEADING_MISSING = "heading missing"
    """No AHRS orientation within the IMU tolerance of the epoch."""
    HEADING_CORRUPT = "heading corrupt"
    """The matched AHRS orientation could not be decoded or is not finite."""
    OUTSIDE_IMAGE = "outside image"
    """The satellite does not project into the image."""
    OUTSIDE_CIRCLE = "outside the fish-eye circle"
    """It projects into the image but outside the circle of the fish-eye lens."""
    UNDECIDED = "camera undecided"
    """The sky segmentation of the image was not valid (too dark, no sky, ...)."""
    PERCEPTION_UNAVAILABLE = "perception unavailable"
    """The perception modules could not be imported."""


def reason_text(reason: UnknownReason | str, detail: str = "") -> str:
    """``reason (detail)``, or the reason alone without a detail; ``''`` for :attr:`UnknownReason.NONE`."""
    r = UnknownReason(reason)
    if r is UnknownReason.NONE:
        return ""
    return f"{r.value} ({detail})" if detail else r.value


def class_labels(cls: npt.ArrayLike) -> npt.NDArray[np.str_]:
    """The :attr:`Visibility.label` of every code of an integer class array (same shape)."""
    codes = np.asarray(cls)
    names = np.array([v.label for v in Visibility])
    if codes.size and (codes.min() < 0 or codes.max() >= len(names)):
        bad = sorted({int(c) for c in codes.ravel() if not 0 <= int(c) < len(names)})
        raise ValueError(f"not a visibility code: {bad[:5]}; the codes are {[int(v) for v in Visibility]}")
    return np.asarray(names[codes.astype(np.intp)], dtype=np.str_)
