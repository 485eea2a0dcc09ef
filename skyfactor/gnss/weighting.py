"""Pseudorange weighting models: each turns a satellite's elevation, C/N0 and error budget into a variance.

Two models ship, both selectable by name (``--weighting``):

- :class:`RtklibWeighting` (``rtklib``): RTKLIB's single-point variance
  ``EFACT^2 (a^2 + b^2 / sin(el)) + code_bias^2 + (0.5 I)^2 + (0.3 / (sin(el) + 0.1))^2 + var_eph``.
  The defaults a = b = 0.9 m are what RTKLIB EX 2.5.1 actually weighted with in the shared reference runs
  (its default code/phase error ratio ``eratio1 = 300`` times ``err = 0.003`` m): the per-satellite sigmas in
  ``rtklib_spp_satellites.csv`` are reproduced to the millimetre with 0.9 m and are 10 % off with 0.3 m.
- :class:`Cn0ElevationWeighting` (``cn0-elevation``): the C/N0 + elevation model of the paper and GraphGNSSLib,
  ``q = 10^(-(C/N0 - T)/a) [((A / 10^(-(F - T)/a)) - 1) / (F - T) (C/N0 - T) + 1] / sin^2(el)``.

A user can plug in a model of their own: any object with a ``name`` and a
``variance_m2(ctx: WeightingContext) -> ndarray`` method satisfies :class:`WeightingModel`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

__all__ = [
    "Cn0ElevationWeighting",
    "RtklibWeighting",
    "WeightingContext",
    "WeightingModel",
    "weighting_from_name",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class WeightingContext:
    """What a weighting model may look at, arrays of shape ``(N,)`` over the satellites of one or more epochs."""

    el_rad: FloatArray
    """Elevation [rad]."""
    cn0_dbhz: FloatArray
    """Carrier-to-noise density [dB-Hz]; NaN when the receiver did not report it."""
    system: npt.NDArray[np.str_]
    """RINEX system letter of each satellite."""
    iono_m: FloatArray
    """Ionospheric delay applied to the pseudorange, on the signal's carrier [m]."""
    var_eph_m2: FloatArray
    """Ephemeris (signal-in-space) variance [m^2]."""


@runtime_checkable
class WeightingModel(Protocol):
    """A pseudorange variance model."""

    @property
    def name(self) -> str:
        """The model's name, as ``--weighting`` spells it."""
        ...

    def variance_m2(self, ctx: WeightingContext) -> FloatArray:
        """Variance [m^2] of each pseudorange in ``ctx``."""
        ...


def _default_efact() -> dict[str, float]:
    return {"G": 1.0, "R": 1.5, "E": 1.0, "C": 1.0, "J": 1.0, "S": 3.0, "I": 1.5}


@dataclass(frozen=True)
class RtklibWeighting:
    """RTKLIB's single-point pseudorange variance (``pntpos.c``: ``varerr`` + code bias + iono + tropo + eph)."""

    name: str = "rtklib"
    a_m: float = 0.9
    """Constant term ``a`` [m]: RTKLIB ``err[1] * eratio[0]`` = 0.003 x 300 with rnx2rtkp EX 2.5's defaults."""
    b_m: float = 0.9
    """Elevation term ``b`` [m], divided by ``sin(el)``: RTKLIB ``err[2] * eratio[0]`` = 0.003 x 300."""
    efact: dict[str, float] = field(default_factory=_default_efact)
    """Per-system error factor (RTKLIB ``EFACT_*``)."""
    code_bias_m: float = 0.3
    """Code-bias error standard deviation [m] (``ERR_CBIAS``)."""
    iono_ratio: float = 0.5
    """Broadcast ionosphere error as a fraction of the delay (``ERR_BRDCI``)."""
    tropo_m: float = 0.3
    """Saastamoinen model error [m] at the zenith, mapped by ``1 / (sin(el) + 0.1)`` (``ERR_SAAS``)."""
    min_el_rad: float = np.deg2rad(5.0)
    """Elevations below this are clamped in the ``b / sin(el)`` term (``MIN_EL``)."""
    include_eph: bool = True
    """Add the ephemeris (URA) variance."""

    def variance_m2(self, ctx: WeightingContext) -> FloatArray:
        """``EFACT^2 (a^2 + b^2/sin(el)) + cbias^2 + (0.5 I)^2 + (0.3/(sin el + 0.1))^2 + var_eph`` [m^2]."""
        el = np.asarray(ctx.el_rad, dtype=np.float64)
        system = np.asarray(ctx.system)
        fact = np.ones(el.shape)
        for letter in np.unique(system):
            fact[system == letter] = self.efact.get(str(letter), 1.0)
        sin_el_clamped = np.sin(np.maximum(el, self.min_el_rad))
        var = fact**2 * (self.a_m**2 + self.b_m**2 / sin_el_clamped)
        var = var + self.code_bias_m**2
        var = var + (self.iono_ratio * np.asarray(ctx.iono_m)) ** 2
        var = var + (self.tropo_m / (np.sin(el) + 0.1)) ** 2
        if self.include_eph:
            var = var + np.asarray(ctx.var_eph_m2, dtype=np.float64)
        return np.asarray(var, dtype=np.float64)


@dataclass(frozen=True)
class Cn0ElevationWeighting:
    """The C/N0 + elevation model (Herrera et al. 2016, as used by the paper and GraphGNSSLib).

    ``q = (1 / sin^2 el) 10^(-(C/N0 - T)/a) [((A / 10^(-(F - T)/a)) - 1) / (F - T) (C/N0 - T) + 1]`` for
    C/N0 < T and ``q = 1`` at or above T (as in the published model and GraphGNSSLib) is the variance in m^2
    (weight ``1/q``).
    """

    name: str = "cn0-elevation"
    t_dbhz: float = 50.0
    """Threshold T [dB-Hz] above which C/N0 no longer matters."""
    a_big: float = 30.0
    """A: the variance factor reached at C/N0 = F."""
    a_small_db: float = 30.0
    """a [dB]: the slope of the exponential term."""
    f_dbhz: float = 10.0
    """F [dB-Hz]: the C/N0 where the factor equals A."""
    cn0_missing_dbhz: float = 35.0
    """C/N0 assumed when the receiver reported none [dB-Hz]."""
    min_el_rad: float = np.deg2rad(5.0)
    """Elevations below this are clamped (keeps ``1/sin^2`` finite)."""

    def variance_m2(self, ctx: WeightingContext) -> FloatArray:
        """``q`` [m^2] per satellite (see the class docstring)."""
        el = np.maximum(np.asarray(ctx.el_rad, dtype=np.float64), self.min_el_rad)
        cn0 = np.asarray(ctx.cn0_dbhz, dtype=np.float64)
        cn0 = np.where(np.isfinite(cn0) & (cn0 > 0.0), cn0, self.cn0_missing_dbhz)
        t, a_big, a, f = self.t_dbhz, self.a_big, self.a_small_db, self.f_dbhz
        ratio = 10.0 ** (-(cn0 - t) / a)
        bracket = ((a_big / 10.0 ** (-(f - t) / a)) - 1.0) / (f - t) * (cn0 - t) + 1.0
        q = np.where(cn0 < t, ratio * bracket / np.sin(el) ** 2, 1.0)
        return np.asarray(q, dtype=np.float64)


def weighting_from_name(name: str) -> WeightingModel:
    """The built-in weighting model called ``name`` (``rtklib`` or ``cn0-elevation``)."""
    models: dict[str, WeightingModel] = {
        "rtklib": RtklibWeighting(),
        "cn0-elevation": Cn0ElevationWeighting(),
    }
    try:
        return models[name]
    except KeyError:
        raise ConfigError(f"unknown weighting model {name!r}; choose one of {', '.join(models)}") from None
