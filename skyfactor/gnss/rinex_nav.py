"""RINEX navigation files: read versions 2.x and 3.02-3.05 (plain or gzip), write RINEX 3.04 mixed.

Supported records: GPS, Galileo, BeiDou, QZSS (Keplerian broadcast ephemerides) and GLONASS (PZ-90 state
vectors). SBAS and IRNSS records are skipped with one warning per file. RINEX 4 files are refused with a
message saying how to convert them.

Times are GPS time (GPST), as GPS week + seconds of week. BeiDou records carry BDT in the file; they are
converted on reading (GPST = BDT + 14 s, GPS week = BDT week + 1356), GLONASS records carry UTC and are
converted with the leap seconds of the file header (or the built-in table).

Layout: one :class:`KeplerEphemerides` per constellation, a structure of arrays over its records sorted by
``(sat, toe, tot, order read)``; identical records (same satellite and the same broadcast values, any
transmission time) appearing in several files or twice in one file are kept once (the first one read).

Fixed-width parsing, as the format defines it: every number is a 19-character field starting at column 4
(RINEX 3) or 3 (RINEX 2), so numbers run together without blanks (``-2.795258832287D+00-9.546...``) are
read correctly; Fortran ``D`` exponents are accepted; blank or missing trailing fields are 0 except the
transmission time and the fit interval (NaN when absent) and the accuracy (NaN, meaning "unknown").
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import gzip
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputFileError
from .constants import BDT_MINUS_GPST_S, SECONDS_PER_WEEK
from .nav_checks import (
    TOT_UNKNOWN_S,
    RecordError,
    check_glonass_fields,
    check_iono,
    check_kepler_fields,
    in_range,
    normalise_week_sow,
)
from .nav_screen import screen_records
from .navdata import KEPLER_SYSTEMS, GlonassEphemerides, KeplerEphemerides, NavData, TimeSystemCorr
from .rinex_nav_write import write_nav
from .time import GPS_EPOCH, gps_leap_seconds, gps_to_datetime

__all__ = [
    "KEPLER_SYSTEMS",
    "GlonassEphemerides",
    "KeplerEphemerides",
    "NavData",
    "TimeSystemCorr",
    "read_nav",
    "write_nav",
]


_BDT_TO_GPST_S = -BDT_MINUS_GPST_S
_HALF_WEEK_S = SECONDS_PER_WEEK / 2.0
FloatArray = npt.NDArray[np.float64]
_SKIPPED_SYSTEMS = {"S": "SBAS", "I": "IRNSS/NavIC"}


# ----------------------------------------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------------------------------------
def _num(text: str) -> float:
    """A Fortran-style number (``D`` or ``E`` exponent); NaN for a blank field.

    Infinite and NaN values written in the file (``inf``, ``nan``, or a number beyond float range) are
    refused: a broadcast field is always a finite number, and a non-finite one would propagate into every
    later computation (or make a time normalisation run forever).
    """
    s = text.strip()
    if not s:
        return math.nan
    try:
        value = float(s.translate(_FORTRAN_EXPONENT))
    except ValueError:
        raise RecordError(f"unreadable number {s!r}") from None
    if not math.isfinite(value):
        raise RecordError(f"non-finite number {s!r}")
    return value


_FORTRAN_EXPONENT = str.maketrans("Dd", "EE")
"""``D`` / ``d`` exponents (Fortran) as ``E``, in one pass."""


def _fields(line: str, start: int, count: int) -> list[float]:
    """The ``count`` D19.12 fields of a data line from column ``start`` (:func:`_num` of each, inlined)."""
    out: list[float] = []
    isfinite = math.isfinite
    table = _FORTRAN_EXPONENT
    for k in range(start, start + 19 * count, 19):
        s = line[k : k + 19].strip()
        if not s:
            out.append(math.nan)
            continue
        try:
            value = float(s.translate(table))
        except ValueError:
            raise RecordError(f"unreadable number {s!r}") from None
        if not isfinite(value):
            raise RecordError(f"non-finite number {s!r}")
        out.append(value)
    return out


_MIN_YEAR = 1980
_MAX_YEAR = 2099


def _gps_week_sow(year: int, month: int, day: int, hour: int, minute: int, sec: float) -> tuple[int, float]:
    """GPS week and seconds of week of a calendar date read in the GPST scale (exact arithmetic)."""
    try:
        days = _dt.date(year, month, day).toordinal() - GPS_EPOCH.toordinal()
    except ValueError as exc:  # day out of range for the month, year out of range
        raise RecordError(f"invalid date {year:04d}-{month:02d}-{day:02d}: {exc}") from None
    week, dow = divmod(days, 7)
    return week, dow * 86400.0 + hour * 3600.0 + minute * 60.0 + sec


def _adjweek(ref_week: int, ref_sow: float, sow: float) -> int:
    """The week that puts ``sow`` within half a week of the reference time (RTKLIB's ``adjweek``)."""
    dt = sow - ref_sow
    if dt < -_HALF_WEEK_S:
        return ref_week + 1
    if dt > _HALF_WEEK_S:
        return ref_week - 1
    return ref_week


def _parse_epoch(text: str, two_digit_year: bool) -> tuple[int, int, int, int, int, float]:
    """The record epoch ``year month day hour minute second``, every part checked (a real calendar date
    between 1980 and 2099, hour 0-23, minute 0-59, second 0-60)."""
    parts = text.split()
    if len(parts) != 6:
        raise RecordError(f"unreadable epoch {text.strip()!r}")
    try:
        year = int(parts[0])
        month, day, hour, minute = (int(p) for p in parts[1:5])
        sec = float(parts[5].replace("D", "E"))
    except ValueError:
        raise RecordError(f"unreadable epoch {text.strip()!r}") from None
    if two_digit_year and 0 <= year < 100:
        year += 2000 if year < 80 else 1900
    if not (
        _MIN_YEAR <= year <= _MAX_YEAR
        and 1 <= month <= 12
        and 1 <= day <= 31
        and 0 <= hour <= 23
        and 0 <= minute <= 59
        and 0.0 <= sec <= 60.0  # False for NaN
    ):
        raise RecordError(
            f"invalid epoch {text.strip()!r} (year {_MIN_YEAR}-{_MAX_YEAR}, month 1-12, hour 0-23, "
            "minute 0-59, second 0-60)"
        )
    _gps_week_sow(year, month, day, hour, minute, sec)  # a real calendar day (not 2024-02-30)
    return year, month, day, hour, minute, sec


@dataclass
class _Header:
    version: float
    file_type: str
    system: str
    end_line: int  # 0-based index of END OF HEADER
    iono: dict[str, list[float]]
    leap_seconds: int | None
    time_corr: list[TimeSystemCorr]
    warnings: list[str]


def _parse_header(path: str, lines: list[str]) -> _Header:
    if not lines or lines[0][60:80].strip() != "RINEX VERSION / TYPE":
        label = lines[0][60:80].strip() if lines else ""
        hint = f" (found {label!r})" if label else ""
        raise InputFileError(
            path,
            f"not a RINEX file: line 1 must carry the label 'RINEX VERSION / TYPE' in columns 61-80{hint}",
            line=1,
        )
    first = lines[0]
    vtext = first[0:9].strip()
    try:
        version = float(vtext)
    except ValueError:
        raise InputFileError(path, f"unreadable RINEX version {vtext!r}", line=1) from None
    file_type = first[20:21].upper()
    system = first[40:41].upper()
    if file_type == "O":
        raise InputFileError(
            path,
            "this is a RINEX observation file, not a navigation file; pass the navigation file "
            "(.nav, .rnx with N in its name, .yyn/.yyg/.yyp) instead",
            line=1,
        )
    if file_type not in ("N", "G", "H", "E", "J", "C", "L", "P"):
        raise InputFileError(
            path, f"not a RINEX navigation file: file type {file_type!r} in line 1 (expected 'N' or 'G')", 1
        )
    if version >= 4.0 and version < 5.0:
        raise InputFileError(
            path,
            f"RINEX {vtext} navigation files are not supported; convert the file to RINEX 3.04 "
            "(e.g. 'gfzrnx -finp FILE -fout OUT -vo 3' or RTKLIB convbin) and pass that",
            line=1,
        )
    if not (2.0 <= version < 4.0):
        raise InputFileError(
            path, f"unknown RINEX version {vtext!r}; versions 2.x and 3.02-3.05 are supported", line=1
        )
    if version < 3.0:
        # RINEX 2: the file type letter names the system ('N' GPS, 'G' GLONASS, 'H' SBAS, 'E' Galileo)
        system = {"N": "G", "G": "R", "H": "S", "E": "E", "J": "J", "C": "C"}.get(file_type, "G")
    elif file_type == "G":
        system = "R"
    elif not system.strip():
        system = "G"

    iono: dict[str, list[float]] = {}
    leap: int | None = None
    corr: list[TimeSystemCorr] = []
    warnings: list[str] = []
    for i, line in enumerate(lines[1:], start=1):
        label = line[60:80].strip()
        try:
            if label == "END OF HEADER":
                return _Header(version, file_type, system, i, iono, leap, corr, warnings)
            if label == "ION ALPHA":
                iono["GPSA"] = check_iono("GPSA", [_num(line[2 + 12 * k : 14 + 12 * k]) for k in range(4)])
            elif label == "ION BETA":
                iono["GPSB"] = check_iono("GPSB", [_num(line[2 + 12 * k : 14 + 12 * k]) for k in range(4)])
            elif label == "IONOSPHERIC CORR":
                key = line[0:4].strip().upper()
                values = [_num(line[5 + 12 * k : 17 + 12 * k]) for k in range(4)]
                if key == "GAL":
                    values = [0.0 if math.isnan(v) else v for v in values]
                iono[key] = check_iono(key, values)
            elif label == "LEAP SECONDS":
                value = int(line[0:6])
                ident = line[24:27].strip().upper()
                if ident == "BDS" or (not ident and system == "C"):
                    value += int(_BDT_TO_GPST_S)  # BDT - UTC -> GPST - UTC
                leap = int(in_range("leap seconds", value, 0, 100))
            elif label == "TIME SYSTEM CORR":
                corr.append(
                    TimeSystemCorr(
                        line[0:4].strip(),
                        _num(line[5:22]),
                        _num(line[22:38]),
                        int(line[38:45] or 0),
                        int(line[45:50] or 0),
                    )
                )
            elif label == "DELTA-UTC: A0,A1,T,W":
                corr.append(
                    TimeSystemCorr(
                        "GPUT", _num(line[3:22]), _num(line[22:41]), int(line[41:50]), int(line[50:59])
                    )
                )
        except (ValueError, RecordError) as exc:
            # every header line read here is optional: an unreadable one is left out (no ionosphere
            # coefficients, leap seconds from the built-in table), and the user is told
            warnings.append(f"{path}:{i + 1}: unreadable header line {label!r} ignored: {exc}")
    raise InputFileError(path, "no 'END OF HEADER' line: the file is truncated or not a RINEX file")


def _read_text(path: Path) -> str:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputFileError(path, f"cannot read navigation file: {exc.strerror or exc}") from None
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as exc:
            raise InputFileError(path, f"corrupt gzip file: {exc}") from None
    elif raw[:2] == b"\x1f\x9d":
        raise InputFileError(path, "UNIX-compressed (.Z) files are not supported; decompress it first")
    return raw.decode("latin-1")


_KEPLER_NAMES = (
    "af0_s af1_sps af2_sps2 iode crs_m delta_n_radps m0_rad cuc_rad e cus_rad sqrt_a_sqrtm toes cic_rad "
    "omega0_rad cis_rad i0_rad crc_m omega_rad omega_dot_radps idot_radps"
).split()
"""RINEX data fields 0..19, in file order (RTKLIB's data[] indices)."""


class _Collector:
    """Accumulates records of all files; builds the arrays at the end."""

    def __init__(self) -> None:
        self.kepler: dict[str, list[dict[str, Any]]] = {s: [] for s in KEPLER_SYSTEMS}
        self.glonass: list[dict[str, Any]] = []


def _kepler_record(
    sys: str, sat: str, toc: tuple[int, int, int, int, int, float], data: list[float]
) -> dict[str, Any]:
    need = 31
    data = data + [math.nan] * (need - len(data))
    for k in range(0, 20):
        if k in (1, 2):
            continue
        if math.isnan(data[k]):
            raise RecordError(f"missing orbit field {k} ({_KEPLER_NAMES[k]})")
    check_kepler_fields(sys, data)
    toc_week, toc_sow = _gps_week_sow(*toc)
    if sys == "C":
        toc_week, toc_sow = normalise_week_sow(toc_week, toc_sow + _BDT_TO_GPST_S)

    def z(k: int) -> float:
        return 0.0 if math.isnan(data[k]) else data[k]

    toes = data[11]
    toe_sow = toes + _BDT_TO_GPST_S if sys == "C" else toes
    _, toe_sow = normalise_week_sow(0, toe_sow)
    toe_week = _adjweek(toc_week, toc_sow, toe_sow)
    tot = data[27]
    if math.isnan(tot) or TOT_UNKNOWN_S[0] <= tot <= TOT_UNKNOWN_S[1]:
        tot_week, tot_sow = toc_week, math.nan
    else:
        _, tot_sow = normalise_week_sow(0, tot + _BDT_TO_GPST_S if sys == "C" else tot)
        tot_week = _adjweek(toc_week, toc_sow, tot_sow)
    rec: dict[str, Any] = {
        "sat": sat,
        "toc_week": toc_week,
        "toc_s": toc_sow,
        "toe_week": toe_week,
        "toe_s": toe_sow,
        "tot_week": tot_week,
        "tot_s": tot_sow,
    }
    for k, name in enumerate(_KEPLER_NAMES):
        if name != "toes":
            rec[name] = z(k)
    rec["iode"] = int(z(3))
    rec["data_source"] = int(z(20)) if sys != "C" else 0
    rec["sv_accuracy_m"] = data[23]
    rec["health"] = int(z(24))
    rec["tgd1_s"] = z(25)
    if sys in ("G", "J"):
        rec["tgd2_s"] = 0.0
        rec["iodc"] = int(data[26]) if not math.isnan(data[26]) else -1
        fit = data[28]
        if sys == "J" and not math.isnan(fit):
            fit = 2.0 if fit == 0.0 else 4.0
        rec["fit_interval_h"] = fit
    elif sys == "E":
        rec["tgd2_s"] = z(26)
        rec["iodc"] = -1
        rec["fit_interval_h"] = math.nan
    else:  # BeiDou
        rec["tgd2_s"] = z(26)
        rec["iodc"] = int(data[28]) if not math.isnan(data[28]) else -1
        rec["fit_interval_h"] = math.nan
    return rec


def _glonass_record(
    sat: str,
    toc: tuple[int, int, int, int, int, float],
    data: list[float],
    version: float,
    leap_header: int | None,
) -> dict[str, Any]:
    data = data + [math.nan] * (19 - len(data))
    for k in range(0, 14):
        if math.isnan(data[k]):
            raise RecordError(f"missing GLONASS field {k}")
    check_glonass_fields(data, version)
    week, sow_utc = _gps_week_sow(*toc)  # the epoch is UTC; computed on the GPS calendar
    tb_utc = math.floor((sow_utc + 450.0) / 900.0) * 900.0
    utc = gps_to_datetime(week, tb_utc)
    leap = leap_header if leap_header is not None else gps_leap_seconds(utc)
    toe_week, toe_sow = normalise_week_sow(week, tb_utc + leap)
    dow = math.floor(sow_utc / 86400.0)
    tod = data[2] if version < 3.0 else math.fmod(data[2], 86400.0)
    tof = tod + dow * 86400.0
    dt = tof - tb_utc
    if dt < -43200.0:
        tof += 86400.0
    elif dt > 43200.0:
        tof -= 86400.0
    tof_week, tof_sow = normalise_week_sow(week, tof + leap)

    def z(k: int) -> float:
        return 0.0 if math.isnan(data[k]) else data[k]

    health = int(z(6))
    if version >= 3.05:
        health |= int(z(18)) << 1
    freq = int(z(10))
    if freq > 128:
        freq -= 256
    return {
        "sat": sat,
        "toe_week": toe_week,
        "toe_s": toe_sow,
        "tof_week": tof_week,
        "tof_s": tof_sow,
        "p": (data[3] * 1e3, data[7] * 1e3, data[11] * 1e3),
        "v": (data[4] * 1e3, data[8] * 1e3, data[12] * 1e3),
        "a": (z(5) * 1e3, z(9) * 1e3, z(13) * 1e3),
        "tau_n_s": -data[0],
        "gamma_n": z(1),
        "freq_channel": freq,
        "health": health,
        "age_d": int(z(14)),
        "dtau_n_s": z(16) if version >= 3.05 else 0.0,
    }


def _read_one(
    path: Path, file_index: int, out: _Collector, warnings: list[str], strict: bool
) -> tuple[_Header, int]:
    """Read one file's records into ``out``; returns the header and the number of records kept.

    Layout: a record is its start line (system letter / PRN in the first columns) and every line up to the
    next start line. Its line count must be the one the format defines (8 for the Keplerian systems, 4 for
    GLONASS and SBAS, 5 for GLONASS in RINEX 3.05); blank lines after a record are allowed. A record with
    more or fewer lines (a duplicated, dropped, blank or foreign line) is reported and skipped as a whole,
    and reading resynchronises on the next start line: fields are never shifted into the wrong slots.
    """
    text = _read_text(path)
    lines = [ln.rstrip("\r") for ln in text.split("\n")]
    spath = str(path)
    head = _parse_header(spath, lines)
    warnings.extend(head.warnings)
    v3 = head.version >= 3.0
    sp = 4 if v3 else 3
    n_used = 0
    skipped_systems: set[str] = set()

    def is_start(ln: str) -> bool:
        if v3:
            return bool(ln[:1].strip())
        return bool(ln[:2].strip())

    def reject(line_no: int, sat: str, why: str) -> None:
        if strict:
            raise InputFileError(spath, f"{sat}: unusable navigation record: {why}", line=line_no)
        warnings.append(f"{spath}:{line_no}: {sat}: navigation record rejected: {why}")

    i = head.end_line + 1
    n = len(lines)
    while i < n:
        ln = lines[i]
        if not ln.strip():
            i += 1
            continue
        start = i
        i += 1
        if not is_start(ln):
            # lines without a record start: skipped together, up to the next start line
            while i < n and not is_start(lines[i]):
                i += 1
            last = max(k for k in range(start, i) if lines[k].strip()) + 1
            where = f"line {start + 1}" if last == start + 1 else f"lines {start + 1}-{last}"
            if strict:
                raise InputFileError(spath, "continuation line without a record start", line=start + 1)
            warnings.append(
                f"{spath}:{start + 1}: continuation line without a record start ({where}); skipped"
            )
            continue
        # system and satellite
        if v3 or (head.system in ("E", "J", "C") and ln[:1].isalpha()):
            letter = ln[0].upper()
            prn_text = ln[1:3]
        else:
            letter = head.system
            prn_text = ln[0:2]
        if letter in ("R", "S"):
            n_lines = 5 if (letter == "R" and head.version >= 3.05) else 4
        else:
            n_lines = 8
        cont: list[str] = []
        while i < n and not is_start(lines[i]):
            cont.append(lines[i])
            i += 1
        while cont and not cont[-1].strip():  # blank lines between records belong to no record
            cont.pop()
        label = f"{letter}{int(prn_text):02d}" if prn_text.strip().isdigit() else repr(ln[:3])
        if letter in _SKIPPED_SYSTEMS:
            if letter not in skipped_systems:
                skipped_systems.add(letter)
                warnings.append(
                    f"{spath}:{start + 1}: {_SKIPPED_SYSTEMS[letter]} records are not supported; skipped"
                )
            continue
        if letter in KEPLER_SYSTEMS or letter == "R":
            if len(cont) != n_lines - 1:
                reject(
                    start + 1,
                    label,
                    f"{len(cont) + 1} lines up to the next record, the format has {n_lines} "
                    "(a duplicated, dropped, blank or foreign line); skipped to the next record",
                )
                continue
            if any(not c.strip() for c in cont):
                blank = next(start + 2 + k for k, c in enumerate(cont) if not c.strip())
                reject(start + 1, label, f"blank line {blank} inside the record")
                continue
        try:
            if letter not in KEPLER_SYSTEMS and letter != "R":
                raise RecordError(f"unknown system letter {letter!r}")
            try:
                prn = int(prn_text)
            except ValueError:
                raise RecordError(f"unreadable satellite number {prn_text!r}") from None
            if not 0 < prn < 100:
                raise RecordError(f"invalid satellite number {prn}")
            sat = label = f"{letter}{prn:02d}"
            epoch_end = sp + 19 if v3 else 22
            toc = _parse_epoch(ln[sp:epoch_end] if v3 else ln[3:22], two_digit_year=not v3)
            data = _fields(ln, epoch_end, 3)
            for c in cont:
                data.extend(_fields(c, sp, 4))
            if letter == "R":
                out.glonass.append(_glonass_record(sat, toc, data, head.version, head.leap_seconds))
            else:
                out.kepler[letter].append(_kepler_record(letter, sat, toc, data))
            rec = out.glonass[-1] if letter == "R" else out.kepler[letter][-1]
            rec["line"] = start + 1
            rec["file_index"] = file_index
            n_used += 1
        except RecordError as exc:
            if strict:
                raise InputFileError(
                    spath, f"{label}: unreadable navigation record: {exc}", line=start + 1
                ) from None
            warnings.append(f"{spath}:{start + 1}: {label}: unreadable navigation record skipped: {exc}")
    return head, n_used


_DEDUPE_SKIP = frozenset({"line", "file_index", "tot_week", "tot_s"})
"""Record fields that do not make two records different (where and when a record was read or sent)."""


def _dedupe_key(rec: dict[str, Any]) -> tuple[Any, ...]:
    """The ``(field, value)`` pairs of a record in field order, NaN as ``'nan'`` (so equal records compare
    equal), without the fields of :data:`_DEDUPE_SKIP`."""
    return tuple(
        (k, "nan" if isinstance(v, float) and v != v else v)
        for k, v in sorted(rec.items(), key=_first)
        if k not in _DEDUPE_SKIP
    )


def _first(item: tuple[str, Any]) -> str:
    return item[0]


def _build_kepler(sys: str, recs: list[dict[str, Any]]) -> KeplerEphemerides | None:
    seen: set[tuple[Any, ...]] = set()
    unique: list[dict[str, Any]] = []
    for r in recs:
        key = _dedupe_key(r)
        if key in seen:
            continue
        seen.add(key)
        unique.append(r)
    if not unique:
        return None
    names = [f.name for f in dataclasses.fields(KeplerEphemerides) if f.name != "system"]
    int_names = {
        "toc_week",
        "toe_week",
        "iode",
        "health",
        "iodc",
        "tot_week",
        "data_source",
        "line",
        "file_index",
    }
    arrays: dict[str, Any] = {}
    for name in names:
        if name == "sat":
            arrays[name] = np.array([r["sat"] for r in unique], dtype="<U3")
        elif name in int_names:
            arrays[name] = np.array([r[name] for r in unique], dtype=np.int64)
        else:
            arrays[name] = np.array([r[name] for r in unique], dtype=np.float64)
    table = KeplerEphemerides(system=sys, **arrays)
    toe_abs = table.toe_week * SECONDS_PER_WEEK + table.toe_s
    tot_abs = np.where(np.isnan(table.tot_s), toe_abs, table.tot_week * SECONDS_PER_WEEK + table.tot_s)
    order = np.lexsort((np.arange(len(table)), tot_abs, toe_abs, table.sat))
    return table.take(order)


def _build_glonass(recs: list[dict[str, Any]]) -> GlonassEphemerides | None:
    seen: set[tuple[Any, ...]] = set()
    unique = []
    for r in recs:
        key = _dedupe_key({k: v for k, v in r.items() if k not in ("tof_week", "tof_s")})
        if key in seen:
            continue
        seen.add(key)
        unique.append(r)
    if not unique:
        return None
    g = GlonassEphemerides(
        sat=np.array([r["sat"] for r in unique], dtype="<U3"),
        toe_week=np.array([r["toe_week"] for r in unique], dtype=np.int64),
        toe_s=np.array([r["toe_s"] for r in unique], dtype=np.float64),
        tof_week=np.array([r["tof_week"] for r in unique], dtype=np.int64),
        tof_s=np.array([r["tof_s"] for r in unique], dtype=np.float64),
        p_ecef_m=np.array([r["p"] for r in unique], dtype=np.float64).reshape(-1, 3),
        v_ecef_mps=np.array([r["v"] for r in unique], dtype=np.float64).reshape(-1, 3),
        a_ecef_mps2=np.array([r["a"] for r in unique], dtype=np.float64).reshape(-1, 3),
        tau_n_s=np.array([r["tau_n_s"] for r in unique], dtype=np.float64),
        gamma_n=np.array([r["gamma_n"] for r in unique], dtype=np.float64),
        freq_channel=np.array([r["freq_channel"] for r in unique], dtype=np.int64),
        health=np.array([r["health"] for r in unique], dtype=np.int64),
        age_d=np.array([r["age_d"] for r in unique], dtype=np.int64),
        dtau_n_s=np.array([r["dtau_n_s"] for r in unique], dtype=np.float64),
        line=np.array([r["line"] for r in unique], dtype=np.int64),
        file_index=np.array([r["file_index"] for r in unique], dtype=np.int64),
    )
    toe_abs = g.toe_week * SECONDS_PER_WEEK + g.toe_s
    tof_abs = g.tof_week * SECONDS_PER_WEEK + g.tof_s
    order = np.lexsort((np.arange(len(g)), tof_abs, toe_abs, g.sat))
    return g.take(order)


def read_nav(
    paths: str | Path | Sequence[str | Path], *, strict: bool = False, check_consistency: bool = True
) -> NavData:
    """Read one or more RINEX navigation files (2.x, 3.02-3.05; plain or gzip) and merge them.

    Records that cannot be read, whose layout does not fit the format, or with a field that is not finite or
    outside what the constellation can broadcast are skipped with a warning ``file:line: sat: ...`` in
    :attr:`NavData.warnings` (``strict=True`` raises :class:`InputFileError` instead). With
    ``check_consistency`` (the default) a record that disagrees with the same satellite's neighbouring
    records is rejected too (:func:`skyfactor.gnss.nav_screen.screen_records`); turn it off only for
    synthetic files whose records are not one orbit. Header values (ionosphere coefficients, leap seconds)
    come from the first file that has them.

    Raises:
        InputFileError: a file is missing, not RINEX navigation, of an unsupported version, or holds no
            usable ephemeris record.
    """
    if isinstance(paths, (str, Path)):
        path_list = [Path(paths)]
    else:
        path_list = [Path(p) for p in paths]
    if not path_list:
        raise InputFileError("<none>", "no navigation file given")
    out = _Collector()
    warnings: list[str] = []
    iono: dict[str, list[float]] = {}
    leap: int | None = None
    corr: dict[str, TimeSystemCorr] = {}
    for index, path in enumerate(path_list):
        n_warn = len(warnings)
        head, n_used = _read_one(path, index, out, warnings, strict)
        if n_used == 0:
            detail = f"; first problem: {warnings[n_warn]}" if len(warnings) > n_warn else ""
            raise InputFileError(
                path,
                "no usable ephemeris records (GPS, Galileo, BeiDou, QZSS or GLONASS) in the file"
                f"{detail}; check that it is a broadcast navigation file",
            )
        for key, values in head.iono.items():
            iono.setdefault(key, values)
        if leap is None:
            leap = head.leap_seconds
        for c in head.time_corr:
            corr.setdefault(c.kind, c)

    kepler: dict[str, KeplerEphemerides] = {}
    for sys in KEPLER_SYSTEMS:
        table = _build_kepler(sys, out.kepler[sys])
        if table is not None:
            kepler[sys] = table

    def klob(a: str, b: str) -> FloatArray | None:
        if a in iono and b in iono:
            return np.array(iono[a] + iono[b], dtype=np.float64)
        return None

    gal = np.array(iono["GAL"][:3], dtype=np.float64) if "GAL" in iono else None
    nav = NavData(
        sources=tuple(str(p) for p in path_list),
        kepler=kepler,
        glonass=_build_glonass(out.glonass),
        iono_gps=klob("GPSA", "GPSB"),
        iono_bds=klob("BDSA", "BDSB"),
        iono_gal=gal,
        iono_qzs=klob("QZSA", "QZSB"),
        leap_seconds=leap,
        warnings=tuple(warnings),
        time_corr=tuple(corr.values()),
    )
    if not check_consistency:
        return nav
    return screen_records(nav, strict=strict)
