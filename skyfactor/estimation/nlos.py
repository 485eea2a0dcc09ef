"""Corrected NLOS pseudoranges: what a method does with the perception's classes and reflection delays.

One function, :func:`corrected_nlos`, used by ``wls-nc``, ``fg-nc`` and ``window`` alike. For each record the
camera calls NLOS (:attr:`~skyfactor.perception.classes.Visibility.NLOS`):

- with a reflection delay ``d`` from the LiDAR: the pseudorange is corrected, ``P - d``, and its variance is
  the inflated one of :func:`skyfactor.factors.noise.nlos_variance_m2` (camera confidence ``c``, correction
  sigma, candidate spread ``s_d``), ``sigma^2 = sigma_wls^2 + sigma_class^2 + sigma_reflector^2``;
- without one: kept as it is (:attr:`UncorrectedNlos.KEEP`, its variance raised by ``uncorrected_sigma_m^2``)
  or left out (:attr:`UncorrectedNlos.EXCLUDE`).

Records the camera calls FOLIAGE (:attr:`~skyfactor.perception.classes.Visibility.FOLIAGE`) are used as LOS
with the inflated variance of :func:`skyfactor.factors.noise.foliage_variance_m2`,
``sigma^2 = (sigma_wls^2 + sigma_canopy^2) / c``; :func:`foliage_extra_variance_m2` gives its excess over the
ordinary variance, which every method that reads the camera adds (``wls-ne``, ``wls-nc``, ``fg-nc``,
``window``).

A confidence that is NaN (no camera call to trust) counts as 0, which the noise model clamps to its
``min_confidence``: the correction is applied with the largest inflation. WLS methods use the offsets,
exclusions and the FOLIAGE inflation only (their NLOS weights stay RTKLIB's); graph methods add all of
:attr:`NlosCorrection.var_extra_m2`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..factors.noise import FoliageNoiseSettings, NlosNoiseSettings, foliage_variance_m2, nlos_variance_m2
from ..perception.classes import Visibility

__all__ = [
    "MIN_REDUNDANCY",
    "NlosCorrection",
    "UncorrectedNlos",
    "corrected_nlos",
    "exclusion_keeping_redundancy",
    "foliage_extra_variance_m2",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

DEFAULT_VAR_WLS_M2 = 25.0
"""Ordinary pseudorange variance assumed for a corrected record when no record has one [m^2]."""


class UncorrectedNlos(StrEnum):
    """What happens to an NLOS record without a reflection delay."""

    KEEP = "keep"
    """Kept uncorrected (with ``uncorrected_sigma_m^2`` added to its variance)."""
    EXCLUDE = "exclude"
    """Left out."""
    EXCLUDE_IF_REDUNDANT = "exclude-if-redundant"
    """Left out in the epochs whose remaining records still leave :data:`MIN_REDUNDANCY` degrees of freedom
    (:func:`exclusion_keeping_redundancy`), kept uncorrected elsewhere: excluding must not wreck the geometry
    (the paper's own argument against ``wls-ne``), or the fix hangs on as many records as unknowns and no
    test can see its error."""


MIN_REDUNDANCY = 2
"""Degrees of freedom (records less unknowns) an epoch keeps when :attr:`UncorrectedNlos.EXCLUDE_IF_REDUNDANT`
leaves its uncorrected NLOS records out: one is needed for the chi-square test to see anything, a second for
the gross-error test to tell which record is wrong."""


def exclusion_keeping_redundancy(
    exclude: npt.ArrayLike,
    usable: npt.ArrayLike,
    epoch_index: npt.ArrayLike,
    system: npt.ArrayLike,
    n_epochs: int,
    min_redundancy: int = MIN_REDUNDANCY,
) -> BoolArray:
    """``exclude`` (M,) restricted to the epochs where the ``usable`` (M,) records not excluded still number at
    least ``3 + (their systems) + min_redundancy`` (one clock per system); ``epoch_index`` (M,) and ``system``
    (M,) the epoch and constellation letter of each record."""
    ex = np.asarray(exclude, dtype=bool)
    ep = np.asarray(epoch_index, dtype=np.int64)
    sys_arr = np.asarray(system)
    rest = np.asarray(usable, dtype=bool) & ~ex
    n_rest = np.bincount(ep[rest], minlength=n_epochs)
    k_sys = np.zeros(n_epochs, dtype=np.int64)
    for letter in np.unique(sys_arr[rest]).tolist():
        k_sys += np.bincount(ep[rest & (sys_arr == letter)], minlength=n_epochs) > 0
    allowed = n_rest - 3 - k_sys >= min_redundancy
    return np.asarray(ex & allowed[ep])


@dataclass(frozen=True)
class NlosCorrection:
    """Per record (M,): the correction, exclusion and variance a method applies."""

    corrected: BoolArray
    """NLOS records with a reflection delay: corrected."""
    uncorrected: BoolArray
    """NLOS records without one."""
    pr_offset_m: FloatArray
    """Subtracted from the pseudorange: the delay where corrected, 0 elsewhere [m]."""
    exclude: BoolArray
    """Records to leave out (the uncorrected NLOS with :attr:`UncorrectedNlos.EXCLUDE`; the candidates with
    :attr:`UncorrectedNlos.EXCLUDE_IF_REDUNDANT`)."""
    var_m2: FloatArray
    """Variance of each record [m^2]: the inflated one where corrected, ``var_wls + uncorrected_sigma^2``
    where kept uncorrected, the FOLIAGE one where FOLIAGE, ``var_wls`` elsewhere (NaN where ``var_wls`` is)."""
    var_extra_m2: FloatArray
    """``var_m2 - var_wls`` where corrected, kept uncorrected or FOLIAGE, 0 elsewhere [m^2] (always finite)."""
    foliage: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """FOLIAGE records (used as LOS with the inflated variance); empty when built without."""

    @property
    def foliage_extra_m2(self) -> FloatArray:
        """:attr:`var_extra_m2` on the FOLIAGE records only, 0 elsewhere [m^2]: what a WLS method adds."""
        if self.foliage.shape != self.var_extra_m2.shape:
            return np.zeros_like(self.var_extra_m2)
        return np.where(self.foliage, self.var_extra_m2, 0.0)


def corrected_nlos(
    cls: npt.ArrayLike,
    confidence: npt.ArrayLike,
    reflection_delay_m: npt.ArrayLike,
    delay_spread_m: npt.ArrayLike,
    var_wls_m2: npt.ArrayLike,
    *,
    uncorrected: UncorrectedNlos | str = UncorrectedNlos.KEEP,
    uncorrected_sigma_m: float = 0.0,
    noise: NlosNoiseSettings = NlosNoiseSettings(),
    considered: npt.ArrayLike | None = None,
    foliage_noise: FoliageNoiseSettings = FoliageNoiseSettings(),
) -> NlosCorrection:
    """The :class:`NlosCorrection` of M records (see the module docstring).

    ``cls`` (M,) :class:`~skyfactor.perception.classes.Visibility` codes; ``confidence`` (M,) the camera's
    probability that the class is right (NaN counts as 0); ``reflection_delay_m`` (M,) reflection delay [m] (NaN: none);
    ``delay_spread_m`` (M,) spread of the reflector candidates' delays [m] (NaN counts as 0); ``var_wls_m2``
    (M,) the ordinary variance [m^2] (NaN where unknown: a corrected record then takes the median of the
    known ones, or 25 m^2 when none is known); ``considered`` (M,) the records the method may use (None: all);
    ``foliage_noise`` the inflation of the FOLIAGE records (:func:`foliage_extra_variance_m2`).
    """
    c = np.asarray(cls)
    conf = np.asarray(confidence, dtype=np.float64)
    d = np.asarray(reflection_delay_m, dtype=np.float64)
    spread = np.asarray(delay_spread_m, dtype=np.float64)
    var_wls = np.asarray(var_wls_m2, dtype=np.float64)
    m = c.shape[0]
    for name, a in (
        ("confidence", conf),
        ("reflection_delay_m", d),
        ("delay_spread_m", spread),
        ("var_wls_m2", var_wls),
    ):
        if a.shape != (m,):
            raise ConfigError(
                f"corrected_nlos: {name} must have one value per record ({m}), got shape {a.shape}"
            )
    if not (np.isfinite(uncorrected_sigma_m) and uncorrected_sigma_m >= 0.0):
        raise ConfigError(f"uncorrected_sigma_m must be a finite number >= 0 m, got {uncorrected_sigma_m}")
    policy = UncorrectedNlos(uncorrected)
    nlos = c == Visibility.NLOS
    if considered is not None:
        nlos = nlos & np.asarray(considered, dtype=bool)
    corrected = nlos & np.isfinite(d)
    uncorr = nlos & ~corrected
    var = var_wls.copy()
    extra = np.zeros(m)
    if np.any(corrected):
        known = np.isfinite(var_wls)
        fill = float(np.median(var_wls[known])) if np.any(known) else DEFAULT_VAR_WLS_M2
        v0 = np.where(known, var_wls, fill)[corrected]
        nn = nlos_variance_m2(
            v0,
            d[corrected],
            np.clip(np.nan_to_num(conf[corrected], nan=0.0), 0.0, 1.0),
            np.nan_to_num(spread[corrected], nan=0.0),
            noise,
        )
        var[corrected] = nn.var_m2
        extra[corrected] = nn.var_m2 - nn.var_wls_m2
    foliage = c == Visibility.FOLIAGE
    if considered is not None:
        foliage = foliage & np.asarray(considered, dtype=bool)
    if np.any(foliage):
        extra_f = foliage_extra_variance_m2(c, conf, var_wls, foliage_noise)
        extra[foliage] = extra_f[foliage]
        var[foliage] = np.where(np.isfinite(var_wls), var_wls, np.nan)[foliage] + extra_f[foliage]
    # EXCLUDE_IF_REDUNDANT: these are the candidates; the caller keeps the epochs' redundancy
    # (exclusion_keeping_redundancy), which needs the epochs this function does not see.
    leave_out = policy in (UncorrectedNlos.EXCLUDE, UncorrectedNlos.EXCLUDE_IF_REDUNDANT)
    exclude = uncorr if leave_out else np.zeros(m, dtype=bool)
    if policy is UncorrectedNlos.KEEP:
        extra[uncorr] = uncorrected_sigma_m**2
        var[uncorr] = var_wls[uncorr] + uncorrected_sigma_m**2
    return NlosCorrection(
        corrected=corrected,
        uncorrected=uncorr,
        pr_offset_m=np.where(corrected, d, 0.0),
        exclude=exclude,
        var_m2=var,
        var_extra_m2=extra,
        foliage=foliage,
    )


def foliage_extra_variance_m2(
    cls: npt.ArrayLike,
    confidence: npt.ArrayLike,
    var_wls_m2: npt.ArrayLike,
    settings: FoliageNoiseSettings = FoliageNoiseSettings(),
) -> FloatArray:
    """(M,) variance added to the FOLIAGE records [m^2], 0 elsewhere: :func:`foliage_variance_m2` minus the
    ordinary variance.

    ``cls`` (M,) :class:`~skyfactor.perception.classes.Visibility` codes; ``confidence`` (M,) the camera's
    confidence (NaN counts as 0: the largest inflation); ``var_wls_m2`` (M,) the ordinary variance [m^2] (NaN
    where unknown: the median of the known ones, or 25 m^2, as for corrected NLOS).
    """
    c = np.asarray(cls)
    conf = np.asarray(confidence, dtype=np.float64)
    var_wls = np.asarray(var_wls_m2, dtype=np.float64)
    if conf.shape != c.shape or var_wls.shape != c.shape:
        raise ConfigError(
            f"foliage_extra_variance_m2: confidence {conf.shape} and var_wls_m2 {var_wls.shape} must have "
            f"one value per record ({c.shape[0]})"
        )
    out = np.zeros(c.shape[0])
    fol = c == Visibility.FOLIAGE
    if not np.any(fol):
        return out
    known = np.isfinite(var_wls)
    fill = float(np.median(var_wls[known])) if np.any(known) else DEFAULT_VAR_WLS_M2
    v0 = np.where(known, var_wls, fill)[fol]
    cf = np.clip(np.nan_to_num(conf[fol], nan=0.0), 0.0, 1.0)
    out[fol] = foliage_variance_m2(v0, cf, settings) - v0
    return out
