"""Noise of corrected-NLOS pseudoranges: one inflation function, from the camera's doubt and the reflectors.

A pseudorange the camera calls NLOS is corrected by the reflection delay ``d`` that the LiDAR's reflector gives.
Its error has three sources, and the variance is their sum::

    sigma^2 = sigma_wls^2 + sigma_reflector^2 + sigma_class^2

- ``sigma_wls^2``: the ordinary pseudorange variance (the weighting model of WLS);
- ``sigma_reflector^2 = sigma_corr^2 + s_d^2``: the correction's own error (LiDAR range and facade model,
  ``sigma_corr``) plus the spread ``s_d`` of the delays of the reflector candidates (zero for one unambiguous
  reflector);
- ``sigma_class^2 = ((1 - c) / c) (sigma_wls^2 + sigma_reflector^2 + d^2)``: the doubt about the classification,
  from the camera's confidence ``c`` in (0, 1].

Where ``sigma_class`` comes from (a mixture read as a tempered likelihood): with probability ``c`` the call is
right and the corrected measurement has variance ``v = sigma_wls^2 + sigma_reflector^2``; with probability
``1 - c`` the signal was direct and subtracting ``d`` adds an error of the size of the delay itself, so the
mean squared error is ``v + (1 - c) d^2``. A measurement trusted with confidence ``c`` should count as ``c``
of a full measurement (the likelihood raised to the power ``c``), which divides the information by ``c``:
``sigma^2 = (v + (1 - c) d^2) / c``. Its limits: ``c = 1`` gives ``v`` (nothing beyond the correction's own
error); ``c -> 0`` gives ``sigma -> inf`` (an unusable measurement). Below ``min_confidence`` the measurement is
given ``c = min_confidence``, i.e. ``1 / min_confidence`` times its variance at least.

A pseudorange the camera calls FOLIAGE (its direction crosses a tree canopy) is used as LOS with the inflated
variance of :func:`foliage_variance_m2`::

    sigma^2 = (sigma_wls^2 + sigma_canopy^2) / c

What the literature says about L-band signals through trees, and why the model is additive and not a
correction: leaves and branches attenuate and scatter, they rarely reflect. Single-tree attenuation at L-band
measured by Vogel and Goldhirsh (IEEE Trans. Antennas Propag. 34(12), 1986; 36(3), 1988) is about 10 dB on
average, 20 dB at worst through dense canopy, and ITU-R P.833 gives the specific attenuation of in-leaf
vegetation at 1-2 GHz as a fraction of a dB to about 1 dB per metre of canopy. Through that loss the code
tracking noise grows (its variance goes as 1 / (C/N0)), and the scattered and diffracted components that
survive bias the code by metres at most; no single reflector delay exists to subtract, so nothing is
corrected. ``sigma_canopy`` [m] is that extra, unmodelled code error; a weighting that reads the measured C/N0
already sees the attenuation. The confidence ``c`` tempers the measurement as for NLOS: a FOLIAGE call trusted
with ``c`` counts as ``c`` of a measurement (``c = 1``: ``sigma_wls^2 + sigma_canopy^2``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

__all__ = [
    "FoliageNoiseSettings",
    "NlosNoise",
    "NlosNoiseSettings",
    "candidate_delay_spread_m",
    "foliage_variance_m2",
    "nlos_variance_m2",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class NlosNoiseSettings:
    """Settings of the corrected-NLOS noise inflation (see the module docstring for the formula)."""

    sigma_correction_m: float = 1.0
    """``sigma_corr``: standard deviation of a reflection-delay correction from one known reflector [m]."""
    min_confidence: float = 1e-3
    """Confidences below this are clamped to it (the variance grows by ``1 / min_confidence`` at most)."""

    def __post_init__(self) -> None:
        if not self.sigma_correction_m >= 0.0:
            raise ConfigError(f"sigma_correction_m must be >= 0 m, got {self.sigma_correction_m}")
        if not 0.0 < self.min_confidence <= 1.0:
            raise ConfigError(f"min_confidence must be in (0, 1], got {self.min_confidence}")


@dataclass(frozen=True)
class NlosNoise:
    """The variance of N corrected-NLOS pseudoranges and its parts [m^2], arrays of shape (N,)."""

    var_m2: FloatArray
    """Total: ``var_wls + var_class + var_reflector``."""
    var_wls_m2: FloatArray
    """The ordinary pseudorange variance."""
    var_class_m2: FloatArray
    """Classification doubt ``((1 - c) / c) (var_wls + var_reflector + d^2)``."""
    var_reflector_m2: FloatArray
    """Correction error ``sigma_corr^2 + s_d^2``."""


def candidate_delay_spread_m(delays_m: npt.ArrayLike, weights: npt.ArrayLike | None = None) -> float:
    """Spread ``s_d`` [m] of one satellite's reflector-candidate delays: their (weighted) standard deviation.

    One candidate (or none) has no spread. ``weights`` (same length, >= 0) e.g. the candidates' likelihoods.
    """
    d = np.asarray(delays_m, dtype=np.float64).ravel()
    if d.size <= 1:
        return 0.0
    w = np.ones_like(d) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    if w.shape != d.shape or np.any(w < 0.0) or not np.sum(w) > 0.0:
        raise ConfigError(
            f"candidate weights must be {d.size} non-negative numbers with a positive sum, got {w.tolist()}"
        )
    mean = np.sum(w * d) / np.sum(w)
    return float(np.sqrt(np.sum(w * (d - mean) ** 2) / np.sum(w)))


def nlos_variance_m2(
    var_wls_m2: npt.ArrayLike,
    reflection_delay_m: npt.ArrayLike,
    confidence: npt.ArrayLike,
    delay_spread_m: npt.ArrayLike = 0.0,
    settings: NlosNoiseSettings = NlosNoiseSettings(),
) -> NlosNoise:
    """Variance of corrected-NLOS pseudoranges, ``sigma^2 = sigma_wls^2 + sigma_class^2 + sigma_reflector^2``.

    ``var_wls_m2`` the ordinary variance [m^2]; ``reflection_delay_m`` the reflection delay subtracted [m];
    ``confidence`` the camera's confidence in the NLOS call, in [0, 1]; ``delay_spread_m`` the spread of the reflector
    candidates' delays (:func:`candidate_delay_spread_m`) [m]. Arrays broadcast. See the module docstring.
    """
    c = np.asarray(confidence, dtype=np.float64)
    if np.any(~np.isfinite(c)) or np.any((c < 0.0) | (c > 1.0)):
        raise ConfigError(f"NLOS confidence must be in [0, 1], got {np.atleast_1d(c)[:5].tolist()}")
    var_wls, d, spread, c = np.broadcast_arrays(
        np.asarray(var_wls_m2, dtype=np.float64),
        np.asarray(reflection_delay_m, dtype=np.float64),
        np.asarray(delay_spread_m, dtype=np.float64),
        np.maximum(c, settings.min_confidence),
    )
    var_refl = settings.sigma_correction_m**2 + spread**2
    var_class = (1.0 - c) / c * (var_wls + var_refl + d**2)
    return NlosNoise(
        var_m2=np.asarray(var_wls + var_class + var_refl),
        var_wls_m2=np.asarray(var_wls, dtype=np.float64),
        var_class_m2=np.asarray(var_class),
        var_reflector_m2=np.asarray(var_refl),
    )


@dataclass(frozen=True)
class FoliageNoiseSettings:
    """Settings of the FOLIAGE noise inflation ``sigma^2 = (sigma_wls^2 + sigma_canopy^2) / c``."""

    sigma_canopy_m: float = 2.0
    """``sigma_canopy``: extra code error of a signal through a tree canopy (scattering, diffraction, the
    tracking noise of a weaker signal) beyond the ordinary variance [m]."""
    min_confidence: float = 0.1
    """Confidences below this are clamped to it (the variance grows by ``1 / min_confidence`` at most)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sigma_canopy_m) and self.sigma_canopy_m >= 0.0):
            raise ConfigError(f"sigma_canopy_m must be a finite number >= 0 m, got {self.sigma_canopy_m}")
        if not 0.0 < self.min_confidence <= 1.0:
            raise ConfigError(f"min_confidence must be in (0, 1], got {self.min_confidence}")


def foliage_variance_m2(
    var_wls_m2: npt.ArrayLike,
    confidence: npt.ArrayLike,
    settings: FoliageNoiseSettings = FoliageNoiseSettings(),
) -> FloatArray:
    """Variance [m^2] of pseudoranges through foliage used as LOS, ``(sigma_wls^2 + sigma_canopy^2) / c``.

    ``var_wls_m2`` the ordinary variance [m^2]; ``confidence`` the camera's confidence in the FOLIAGE call, in
    [0, 1] (clamped below to ``settings.min_confidence``). Arrays broadcast. See the module docstring for the
    literature behind the model.
    """
    c = np.asarray(confidence, dtype=np.float64)
    if np.any(~np.isfinite(c)) or np.any((c < 0.0) | (c > 1.0)):
        raise ConfigError(f"foliage confidence must be in [0, 1], got {np.atleast_1d(c)[:5].tolist()}")
    var_wls = np.asarray(var_wls_m2, dtype=np.float64)
    return np.asarray((var_wls + settings.sigma_canopy_m**2) / np.maximum(c, settings.min_confidence))
