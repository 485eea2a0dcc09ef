"""What a broadcast navigation record can hold: the field ranges every value of a RINEX nav record is checked
against when it is read (see the block comment below for the sources), and the exception a failed check raises.

The checks raise :class:`RecordError`; :func:`skyfactor.gnss.rinex_nav.read_nav` turns it into a warning
naming the file, line and satellite, and rejects the record.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .constants import SECONDS_PER_WEEK

__all__ = [
    "TOT_UNKNOWN_S",
    "RecordError",
    "as_int",
    "check_glonass_fields",
    "check_iono",
    "check_kepler_fields",
    "in_range",
    "normalise_week_sow",
]


class RecordError(ValueError):
    """A record that cannot be used; the message says why."""


def in_range(what: str, value: float, lo: float, hi: float, ref: str = "") -> float:
    """``value`` when ``lo <= value <= hi``; else a :class:`RecordError` naming the field and its range."""
    if not (lo <= value <= hi):  # False for NaN
        src = f", {ref}" if ref else ""
        raise RecordError(f"{what} = {value:.12g} outside [{lo:.6g}, {hi:.6g}]{src}")
    return value


def as_int(what: str, value: float, lo: int, hi: int, ref: str = "") -> int:
    """An integer-valued field (IODE, health, channel...) in ``[lo, hi]``; a fraction means a corrupt value."""
    in_range(what, value, lo, hi, ref)
    if value != round(value):
        raise RecordError(f"{what} = {value:.12g} is not a whole number")
    return round(value)


# Klobuchar coefficient field ranges (IS-GPS-200 Table 20-X: alpha_n 8 bits x 2^-30, 2^-27, 2^-24, 2^-24 s/sc^n;
# beta_n 8 bits x 2^11, 2^14, 2^16, 2^16 s/sc^n; the BeiDou and QZSS ICDs use the same scales), 1 % margin
_KLOBUCHAR_MAX = (1.2e-7, 9.6e-7, 7.7e-6, 7.7e-6, 2.65e5, 2.1e6, 8.5e6, 8.5e6)
# Galileo NeQuick ai0 11 bits x 2^-2 (0..511.75 sfu), ai1 11 bits x 2^-8 (+-4), ai2 14 bits x 2^-15 (+-0.25)
_NEQUICK_MAX = (512.0, 4.0, 0.25, 0.25)


def check_iono(key: str, values: list[float]) -> list[float]:
    if key == "GAL":
        limits: Sequence[float] = _NEQUICK_MAX
    else:
        limits = _KLOBUCHAR_MAX[4:] if key.endswith("B") else _KLOBUCHAR_MAX[:4]
    for k, (v, lim) in enumerate(zip(values, limits, strict=True)):
        if math.isnan(v):
            raise RecordError(f"coefficient {k} is blank")
        in_range(f"coefficient {k}", v, -lim, lim, "the broadcast field range")
    return values


# ----------------------------------------------------------------------------------------------------------
# Field validation
#
# Every numeric field of a record is checked where it is read: finite, and within what a broadcast message of
# the constellation can hold (the field's bit width times its scale factor; IS-GPS-200 Tables 20-I and 20-III,
# Galileo OS SIS ICD Tables 57, 60 and 63, BeiDou ICD B1I / B3I Tables 5-x (D1 / D2), IS-QZSS-PNT,
# GLONASS ICD 5.1 Table 4.5), or, for the orbit size, shape and inclination, within what the constellation's
# orbits can physically be. A record that fails is rejected with a warning naming the file, line and
# satellite; the satellite falls back to its other records.
# ----------------------------------------------------------------------------------------------------------
_ANGLE_MAX_RAD = (
    2.0 * math.pi
)  # M0, Omega0, omega: +-1 semicircle broadcast; +-2 pi tolerated (writers' wraps)

# (description, lo, hi, source) per RINEX data index; the widest field range of the Keplerian constellations
_KEPLER_COMMON: dict[int, tuple[str, float, float, str]] = {
    4: ("Crs [m]", -2048.0, 2048.0, "GPS/Galileo 16 bits x 2^-5 m, BeiDou 18 bits x 2^-6 m"),
    5: ("Delta n [rad/s]", -1.2e-8, 1.2e-8, "16 bits x 2^-43 semicircle/s"),
    6: ("M0 [rad]", -_ANGLE_MAX_RAD, _ANGLE_MAX_RAD, "+-1 semicircle"),
    7: ("Cuc [rad]", -6.2e-5, 6.2e-5, "16 bits x 2^-29 rad (BeiDou 18 bits x 2^-31 rad)"),
    9: ("Cus [rad]", -6.2e-5, 6.2e-5, "16 bits x 2^-29 rad (BeiDou 18 bits x 2^-31 rad)"),
    11: ("toe [s of week]", 0.0, SECONDS_PER_WEEK - 1e-9, "within the week"),
    12: ("Cic [rad]", -6.2e-5, 6.2e-5, "16 bits x 2^-29 rad (BeiDou 18 bits x 2^-31 rad)"),
    13: ("Omega0 [rad]", -_ANGLE_MAX_RAD, _ANGLE_MAX_RAD, "+-1 semicircle"),
    14: ("Cis [rad]", -6.2e-5, 6.2e-5, "16 bits x 2^-29 rad (BeiDou 18 bits x 2^-31 rad)"),
    16: ("Crc [m]", -2048.0, 2048.0, "GPS/Galileo 16 bits x 2^-5 m, BeiDou 18 bits x 2^-6 m"),
    17: ("omega [rad]", -_ANGLE_MAX_RAD, _ANGLE_MAX_RAD, "+-1 semicircle"),
    18: ("OmegaDot [rad/s]", -3.0e-6, 3.0e-6, "24 bits x 2^-43 semicircle/s"),
    19: ("IDOT [rad/s]", -2.93e-9, 2.93e-9, "14 bits x 2^-43 semicircle/s"),
    21: ("week", -9999.0, 9999.0, "a week number (not used: the week comes from the clock epoch)"),
    23: ("SV accuracy [m]", -1.0, 1e5, "URA / SISA (-1: Galileo NAPA)"),
}


@dataclass(frozen=True)
class _KeplerLimits:
    """What the broadcast ephemeris of one constellation can hold (|x| limits unless a range)."""

    af0_s: float
    af1_sps: float
    af2_sps2: float
    tgd_s: float
    e_max: float
    sqrt_a_bands: tuple[tuple[float, float], ...]
    """Allowed sqrt(A) intervals [sqrt(m)]: MEO and, where the constellation has them, IGSO / GEO."""
    i0_deg: tuple[float, float]
    source: str


def _sqrt_band(a_lo_km: float, a_hi_km: float) -> tuple[float, float]:
    return math.sqrt(a_lo_km * 1e3), math.sqrt(a_hi_km * 1e3)


_MEO_GPS = _sqrt_band(26_000.0, 27_100.0)  # nominal A 26,560 km
_MEO_GAL = _sqrt_band(27_500.0, 30_200.0)  # nominal 29,600 km; E14/E18 (eccentric, A 27,977 km)
_MEO_BDS = _sqrt_band(27_300.0, 28_500.0)  # nominal 27,906 km
_GEO_IGSO = _sqrt_band(41_500.0, 42_800.0)  # nominal 42,164 km (BeiDou GEO/IGSO, QZSS QZO/GEO)

_AF0_1MS = 1e-3
_KEPLER_LIMITS: dict[str, _KeplerLimits] = {
    # IS-GPS-200: af0 22 bits x 2^-31 s, af1 16 bits x 2^-43, af2 8 bits x 2^-55, TGD 8 bits x 2^-31 s;
    # e <= 0.03 (the ICD's effective range). The af0 limits of GPS, QZSS and BeiDou (2^-10 s = 0.977 ms) are
    # rounded up to 1 ms.
    "G": _KeplerLimits(_AF0_1MS, 2.0**-28, 2.0**-48, 2.0**-24, 0.03, (_MEO_GPS,), (45.0, 65.0), "IS-GPS-200"),
    # Galileo OS SIS ICD: af0 31 bits x 2^-34, af1 21 bits x 2^-46, af2 6 bits x 2^-59, BGD 10 bits x 2^-32;
    # e up to 0.2 for E14 / E18 (0.16)
    "E": _KeplerLimits(
        2.0**-4, 2.0**-26, 2.0**-54, 2.0**-23, 0.2, (_MEO_GAL,), (45.0, 65.0), "Galileo OS SIS ICD"
    ),
    # BeiDou ICD (B1I D1/D2, B-CNAV): a0 24 bits x 2^-33, a1 22 bits x 2^-50, a2 11 bits x 2^-66,
    # TGD 10 bits x 0.1 ns; GEO inclination near 0, MEO / IGSO 55 deg
    "C": _KeplerLimits(
        _AF0_1MS, 2.0**-29, 2.0**-56, 51.2e-9, 0.05, (_MEO_BDS, _GEO_IGSO), (0.0, 65.0), "BeiDou ICD"
    ),
    # IS-QZSS-PNT: GPS field layout; QZO e 0.075 +- 0.015, i 41 deg; QZS-3 GEO
    "J": _KeplerLimits(_AF0_1MS, 2.0**-28, 2.0**-48, 2.0**-24, 0.1, (_GEO_IGSO,), (0.0, 65.0), "IS-QZSS-PNT"),
}

# RINEX 3 "transmission time unknown" value (0.9999E+09)
TOT_UNKNOWN_S = (0.9e9, 1.1e9)
"""RINEX 3 writes 0.9999E+09 for an unknown transmission time: values in this interval mean "unknown"."""


def _kepler_screen(sys: str) -> tuple[tuple[int, float, float, bool, bool], ...]:
    """The checks of :func:`check_kepler_fields` for ``sys`` except sqrt(A) and the transmission time, as
    ``(index, lo, hi, blank allowed, whole number)``."""
    lim = _KEPLER_LIMITS[sys]
    rows: list[tuple[int, float, float, bool, bool]] = [
        (k, lo, hi, True, False) for k, (_, lo, hi, _) in _KEPLER_COMMON.items()
    ]
    rows.append((0, -lim.af0_s, lim.af0_s, False, False))
    rows += [(1, -lim.af1_sps, lim.af1_sps, True, False), (2, -lim.af2_sps2, lim.af2_sps2, True, False)]
    rows.append((8, 0.0, lim.e_max, False, False))
    rows.append((15, math.radians(lim.i0_deg[0]), math.radians(lim.i0_deg[1]), False, False))
    rows += [(k, -lim.tgd_s, lim.tgd_s, True, False) for k in ((25, 26) if sys in ("E", "C") else (25,))]
    rows += [(3, 0.0, 1023.0, True, True), (20, 0.0, 65535.0, True, True), (24, 0.0, 4095.0, True, True)]
    if sys in ("G", "J"):
        rows += [(26, 0.0, 1023.0, True, True), (28, 0.0, 1000.0, True, False)]
    if sys == "C":
        rows.append((28, 0.0, 1023.0, True, True))
    return tuple(rows)


_KEPLER_SCREEN = {s: _kepler_screen(s) for s in _KEPLER_LIMITS}
"""Per constellation, the field checks of :func:`check_kepler_fields` as plain comparisons."""


def _kepler_fields_pass(sys: str, data: list[float]) -> bool:
    """True when every check of :func:`check_kepler_fields` passes (the same comparisons, without building
    any message); False sends the record through the checks that name the failing field."""
    for k, lo, hi, blank_ok, whole in _KEPLER_SCREEN[sys]:
        v = data[k]
        if v != v:
            if blank_ok:
                continue
            return False
        if not lo <= v <= hi or (whole and v != round(v)):
            return False
    sqrt_a = data[10]
    if not any(lo <= sqrt_a <= hi for lo, hi in _KEPLER_LIMITS[sys].sqrt_a_bands):
        return False
    tot = data[27]
    if tot == tot and not TOT_UNKNOWN_S[0] <= tot <= TOT_UNKNOWN_S[1]:
        return bool(-SECONDS_PER_WEEK <= tot <= 2.0 * SECONDS_PER_WEEK)
    return True


def check_kepler_fields(sys: str, data: list[float]) -> None:
    """Range of every numeric field of a Keplerian record (``data`` in RINEX order, NaN = blank)."""
    if not _kepler_fields_pass(sys, data):
        _check_kepler_fields_one_by_one(sys, data)


def _check_kepler_fields_one_by_one(sys: str, data: list[float]) -> None:
    """The checks of :func:`check_kepler_fields` in order, raising :class:`RecordError` at the first that fails."""
    lim = _KEPLER_LIMITS[sys]
    for k, (what, lo, hi, ref) in _KEPLER_COMMON.items():
        if not math.isnan(data[k]):  # the orbit fields are never blank (checked before)
            in_range(what, data[k], lo, hi, ref)
    src = lim.source
    in_range("af0 [s]", data[0], -lim.af0_s, lim.af0_s, f"{src} clock bias field range")
    for k, what, bound in ((1, "af1 [s/s]", lim.af1_sps), (2, "af2 [s/s^2]", lim.af2_sps2)):
        if not math.isnan(data[k]):
            in_range(what, data[k], -bound, bound, f"{src} field range")
    in_range("e", data[8], 0.0, lim.e_max, src)
    sqrt_a = data[10]
    if not any(lo <= sqrt_a <= hi for lo, hi in lim.sqrt_a_bands):
        bands = " or ".join(f"[{lo:.1f}, {hi:.1f}]" for lo, hi in lim.sqrt_a_bands)
        raise RecordError(f"sqrt(A) = {sqrt_a:.12g} sqrt(m) outside {bands} (the orbits of {src})")
    i_lo, i_hi = lim.i0_deg
    in_range("i0 [rad]", data[15], math.radians(i_lo), math.radians(i_hi), f"{i_lo:g}-{i_hi:g} deg, {src}")
    tgd_fields = (25, 26) if sys in ("E", "C") else (25,)
    for k in tgd_fields:
        if not math.isnan(data[k]):
            name = {"G": "TGD", "J": "TGD", "E": "BGD", "C": "TGD"}[sys] + ("2" if k == 26 else "")
            in_range(f"{name} [s]", data[k], -lim.tgd_s, lim.tgd_s, f"{src} field range")
    if not math.isnan(data[3]):
        as_int("IODE", data[3], 0, 1023)
    if not math.isnan(data[20]):
        as_int("codes / data sources", data[20], 0, 65535)
    if not math.isnan(data[24]):
        as_int("SV health", data[24], 0, 4095)
    if sys in ("G", "J") and not math.isnan(data[26]):
        as_int("IODC", data[26], 0, 1023)
    if sys == "C" and not math.isnan(data[28]):
        as_int("AODC", data[28], 0, 1023)
    if sys in ("G", "J") and not math.isnan(data[28]):
        in_range("fit interval", data[28], 0.0, 1000.0, "hours (QZSS: flag)")
    tot = data[27]
    if not math.isnan(tot) and not TOT_UNKNOWN_S[0] <= tot <= TOT_UNKNOWN_S[1]:
        in_range("transmission time [s]", tot, -SECONDS_PER_WEEK, 2.0 * SECONDS_PER_WEEK, "seconds of week")


# GLONASS ICD 5.1 Table 4.5 field ranges (RINEX units: km, km/s, km/s^2) and the orbit (radius 25,510 km,
# e < 0.01; speed in the Earth-fixed frame 3.9 km/s +- |omega_E x r| = 1.9 km/s)
_GLO_TAU_MAX_S = 2.0**-9  # tau_n: 22 bits x 2^-30 s
_GLO_GAMMA_MAX = 2.0**-30  # gamma_n: 11 bits x 2^-40
_GLO_ACC_MAX_KMPS2 = 2.0**-26  # 5 bits x 2^-30 km/s^2
_GLO_VEL_MAX_KMPS = 8.0  # 24 bits x 2^-20 km/s
_GLO_RADIUS_KM = (24_800.0, 26_200.0)
_GLO_SPEED_KMPS = (1.5, 6.5)
_GLO_DTAU_MAX_S = 2.0**-26  # Delta tau_n: 5 bits x 2^-30 s
_GLO_REF = "GLONASS ICD 5.1"


def check_glonass_fields(data: list[float], version: float) -> None:
    in_range("-TauN [s]", data[0], -_GLO_TAU_MAX_S, _GLO_TAU_MAX_S, f"{_GLO_REF} field range")
    if not math.isnan(data[1]):
        in_range("GammaN", data[1], -_GLO_GAMMA_MAX, _GLO_GAMMA_MAX, f"{_GLO_REF} field range")
    in_range("message frame time [s]", data[2], -86400.0, SECONDS_PER_WEEK + 86400.0, "seconds of day/week")
    pos, vel = (data[3], data[7], data[11]), (data[4], data[8], data[12])
    for axis, k in zip("xyz", (5, 9, 13), strict=True):
        if not math.isnan(data[k]):
            in_range(f"a{axis} [km/s^2]", data[k], -_GLO_ACC_MAX_KMPS2, _GLO_ACC_MAX_KMPS2, _GLO_REF)
    for axis, v in zip("xyz", vel, strict=True):
        in_range(f"v{axis} [km/s]", v, -_GLO_VEL_MAX_KMPS, _GLO_VEL_MAX_KMPS, f"{_GLO_REF} field range")
    in_range("|position| [km]", math.hypot(*pos), *_GLO_RADIUS_KM, "the GLONASS orbit")
    in_range("|velocity| [km/s]", math.hypot(*vel), *_GLO_SPEED_KMPS, "the GLONASS orbit, Earth-fixed")
    if not math.isnan(data[6]):
        as_int("health", data[6], 0, 15)
    if not math.isnan(data[10]):
        as_int("frequency number", data[10], -7, 13)
    if not math.isnan(data[14]):
        as_int("age of operation information [days]", data[14], 0, 31)
    if version >= 3.05:
        if not math.isnan(data[15]):
            as_int("status flags", data[15], 0, 1023)
        if not math.isnan(data[16]):
            in_range("delta TauN [s]", data[16], -_GLO_DTAU_MAX_S, _GLO_DTAU_MAX_S, _GLO_REF)
        if not math.isnan(data[17]):
            as_int("URAI", data[17], 0, 15)
        if not math.isnan(data[18]):
            as_int("health flags", data[18], 0, 15)


def normalise_week_sow(week: int, sow: float) -> tuple[int, float]:
    """``(week, sow)`` with ``0 <= sow < 604800`` (closed form: no loop, so a huge value cannot hang it)."""
    if not math.isfinite(sow) or abs(sow) > 1e4 * SECONDS_PER_WEEK:
        raise RecordError(f"time {sow!r} s is not a usable seconds-of-week value")
    shift = math.floor(sow / SECONDS_PER_WEEK)
    sow -= shift * SECONDS_PER_WEEK
    if sow >= SECONDS_PER_WEEK:  # rounding of a value just below a week boundary
        sow -= SECONDS_PER_WEEK
        shift += 1
    return week + shift, sow
