"""RINEX 3.04 observation writer: the inverse of the reader for what :class:`ObsData` holds.

Used by the simulator to write recordings in exactly the format a real one has, and to write back a file that
was read (:func:`write_obs_data`). Values are written as F14.3 with loss-of-lock and signal-strength indicators;
epochs in GPST to 1e-7 s. Reading the written file gives back the same arrays (to the written precision).
"""

from __future__ import annotations

import datetime as _dt
import gzip
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .constants import SECONDS_PER_WEEK
from .obs_codes import SYSTEM_NAMES
from .obsdata import ObsData, ObsHeader
from .time import GPS_EPOCH

__all__ = ["obs_bytes", "obs_data_bytes", "write_obs", "write_obs_data"]

_GPS_EPOCH_ORDINAL = GPS_EPOCH.toordinal()
_WEEK_S = int(SECONDS_PER_WEEK)


def _hline(content: str, label: str) -> str:
    return f"{content[:60]:<60}{label:<20}\n"


def _calendar(week: int, isec: int) -> tuple[int, int, int, int, int, int]:
    """Calendar date and time (GPST) of a GPS week and whole seconds of week."""
    total = week * _WEEK_S + isec
    days, sod = divmod(total, 86400)
    d = _dt.date.fromordinal(_GPS_EPOCH_ORDINAL + days)
    return d.year, d.month, d.day, sod // 3600, (sod % 3600) // 60, sod % 60


def _split_tow(week: int, tow_s: float) -> tuple[int, int, str]:
    """(week, whole seconds of week, 7 fractional digits) of a time, carrying a fraction that rounds to 1."""
    isec = math.floor(tow_s)
    frac = round((tow_s - isec) * 1e7)
    if frac >= 10_000_000:
        isec += 1
        frac -= 10_000_000
    wk, isec = divmod(isec, _WEEK_S)
    return week + wk, isec, f"{frac:07d}"


def _obs_field(v: float, li: int, si: int) -> str:
    if not math.isfinite(v):
        num = " " * 14
    else:
        num = f"{v:14.3f}"
        if len(num) > 14:
            raise ValueError(f"observation {v!r} does not fit the RINEX F14.3 field")
    return num + (str(li) if 0 < li <= 9 else " ") + (str(si) if 0 < si <= 9 else " ")


def write_obs(
    path: str | Path,
    header: ObsHeader,
    week: npt.ArrayLike,
    tow_s: npt.ArrayLike,
    epoch_index: npt.ArrayLike,
    sat: npt.ArrayLike,
    obs: Mapping[str, npt.ArrayLike],
    *,
    lli: Mapping[str, npt.ArrayLike] | None = None,
    ssi: Mapping[str, npt.ArrayLike] | None = None,
    flag: npt.ArrayLike | None = None,
    clock_offset_s: npt.ArrayLike | None = None,
    program: str = "skyfactor",
    run_by: str = "",
    run_date_utc: _dt.datetime | None = None,
) -> None:
    """Write a RINEX 3.04 observation file (plain text; a name ending in ``.gz`` is gzip-compressed).

    The arguments are those of :func:`obs_bytes`, which this writes to ``path``.
    """
    p = Path(path)
    text = obs_bytes(
        header, week, tow_s, epoch_index, sat, obs, lli=lli, ssi=ssi, flag=flag, clock_offset_s=clock_offset_s,
        program=program, run_by=run_by, run_date_utc=run_date_utc, compress=p.suffix == ".gz",
    )  # fmt: skip
    p.write_bytes(text)


def obs_bytes(
    header: ObsHeader,
    week: npt.ArrayLike,
    tow_s: npt.ArrayLike,
    epoch_index: npt.ArrayLike,
    sat: npt.ArrayLike,
    obs: Mapping[str, npt.ArrayLike],
    *,
    lli: Mapping[str, npt.ArrayLike] | None = None,
    ssi: Mapping[str, npt.ArrayLike] | None = None,
    flag: npt.ArrayLike | None = None,
    clock_offset_s: npt.ArrayLike | None = None,
    program: str = "skyfactor",
    run_by: str = "",
    run_date_utc: _dt.datetime | None = None,
    compress: bool = False,
) -> bytes:
    """The bytes of a RINEX 3.04 observation file (``compress``: gzip-compressed, as for a ``.gz`` name).

    Args:
        header: marker, receiver, antenna, position, interval, GLONASS slots, comments and, per system, the
            codes to write (``header.obs_types``; the file's system is its only letter, or 'M'). Epochs are
            written in GPST; TIME OF FIRST OBS declares GPS unless ``header.time_system`` is GAL, QZS or IRN
            (aligned with GPST).
        week, tow_s: (E,) GPS week and GPST seconds of week of each epoch (written to 1e-7 s).
        epoch_index: (M,) epoch of each record, non-decreasing.
        sat: (M,) RINEX 3 satellite ids.
        obs: code -> (M,) values (F14.3: to 1 mm, 1e-3 cycle, 1e-3 Hz); NaN is written blank. Each record
            writes the codes of its system's ``header.obs_types`` entry; missing codes are blank.
        lli, ssi: code -> (M,) indicators 0-9 (0 written blank).
        flag: (E,) epoch flags 0 or 1 (default 0).
        clock_offset_s: (E,) receiver clock offset [s] (NaN or None: blank).
        run_date_utc: date for PGM / RUN BY / DATE (default: now); fix it for byte-identical output.

    Raises:
        ValueError: inconsistent shapes, records not grouped by epoch, a system or code missing from
            ``header.obs_types``, or a value too large for F14.3.
    """
    wk = np.asarray(week, dtype=np.int64).reshape(-1)
    tow = np.asarray(tow_s, dtype=np.float64).reshape(-1)
    ei = np.asarray(epoch_index, dtype=np.int64).reshape(-1)
    sats = np.asarray(sat, dtype="<U3").reshape(-1)
    e, m = wk.shape[0], sats.shape[0]
    if tow.shape[0] != e or ei.shape[0] != m:
        raise ValueError(
            f"week/tow_s must have one entry per epoch and epoch_index/sat one per record: "
            f"got {e}, {tow.shape[0]} epochs and {ei.shape[0]}, {m} records"
        )
    if m and (np.any(np.diff(ei) < 0) or ei[0] < 0 or ei[-1] >= e):
        raise ValueError("epoch_index must be non-decreasing and within [0, E): records grouped per epoch")
    flags = np.zeros(e, dtype=np.int64) if flag is None else np.asarray(flag, dtype=np.int64).reshape(-1)
    clocks = (
        np.full(e, np.nan) if clock_offset_s is None else np.asarray(clock_offset_s, np.float64).reshape(-1)
    )
    if flags.shape[0] != e or clocks.shape[0] != e:
        raise ValueError("flag and clock_offset_s must have one entry per epoch")
    if np.any((flags < 0) | (flags > 1)):
        raise ValueError("write_obs writes observation epochs only: flag must be 0 or 1")
    vals = {c: np.asarray(v, dtype=np.float64).reshape(-1) for c, v in obs.items()}
    llis = {c: np.asarray(v, dtype=np.int64).reshape(-1) for c, v in (lli or {}).items()}
    ssis = {c: np.asarray(v, dtype=np.int64).reshape(-1) for c, v in (ssi or {}).items()}
    for name, dct in (("obs", vals), ("lli", llis), ("ssi", ssis)):
        for c, v in dct.items():
            if v.shape[0] != m:
                raise ValueError(f"{name}[{c!r}] has {v.shape[0]} entries, expected one per record ({m})")
    letters = sorted(set(sats.astype("<U1").tolist()))
    missing = [s for s in letters if s not in header.obs_types]
    if missing:
        raise ValueError(f"satellites of system(s) {missing} but header.obs_types has no codes for them")
    listed = {c for codes in header.obs_types.values() for c in codes}
    unlisted = sorted(c for c in vals if c not in listed)
    if unlisted:
        raise ValueError(
            f"obs codes {unlisted} are not in any system's header.obs_types; add them or drop them"
        )

    systems = sorted(header.obs_types)
    sys_letter = systems[0] if len(systems) == 1 else "M"
    ts = header.time_system if header.time_system in ("GAL", "QZS", "IRN") else "GPS"
    date = (run_date_utc or _dt.datetime.now(_dt.UTC)).strftime("%Y%m%d %H%M%S UTC")
    out: list[str] = [
        _hline(
            f"{3.04:9.2f}{'':11}{'OBSERVATION DATA':<20}{SYSTEM_NAMES[sys_letter]:<20}",
            "RINEX VERSION / TYPE",
        ),
        _hline(f"{program[:20]:<20}{run_by[:20]:<20}{date:<20}", "PGM / RUN BY / DATE"),
    ]
    out += [_hline(c, "COMMENT") for c in header.comments]
    out.append(_hline(header.marker_name, "MARKER NAME"))
    out.append(_hline(f"{'':<20}{'':<40}", "OBSERVER / AGENCY"))
    out.append(_hline(f"{'':<20}{header.receiver[:20]:<20}{'':<20}", "REC # / TYPE / VERS"))
    out.append(_hline(f"{'':<20}{header.antenna[:20]:<20}", "ANT # / TYPE"))
    pos = np.zeros(3) if header.approx_position_ecef_m is None else np.asarray(header.approx_position_ecef_m)
    out.append(_hline("".join(f"{v:14.4f}" for v in pos), "APPROX POSITION XYZ"))
    hen = np.zeros(3) if header.antenna_delta_hen_m is None else np.asarray(header.antenna_delta_hen_m)
    out.append(_hline("".join(f"{v:14.4f}" for v in hen), "ANTENNA: DELTA H/E/N"))
    for s in systems:
        codes = header.obs_types[s]
        for q in range(0, max(1, len(codes)), 13):
            head = f"{s}  {len(codes):3d}" if q == 0 else " " * 6
            out.append(_hline(head + "".join(f" {c:<3}" for c in codes[q : q + 13]), "SYS / # / OBS TYPES"))
    if header.interval_s is not None:
        out.append(_hline(f"{header.interval_s:10.3f}", "INTERVAL"))
    if e:
        w0, i0, f0 = _split_tow(int(wk[0]), float(tow[0]))
        y, mo, d, h, mi, s0 = _calendar(w0, i0)
        out.append(_hline(f"{y:6d}{mo:6d}{d:6d}{h:6d}{mi:6d}{s0:5d}.{f0}{'':5}{ts:<3}", "TIME OF FIRST OBS"))
    if header.leap_seconds is not None:
        out.append(_hline(f"{header.leap_seconds:6d}", "LEAP SECONDS"))
    if header.glonass_slots:
        items = sorted(header.glonass_slots.items())
        for q in range(0, len(items), 8):
            head = f"{len(items):3d} " if q == 0 else " " * 4
            body = "".join(f"{sv:<3} {k:2d} " for sv, k in items[q : q + 8])
            out.append(_hline(head + body, "GLONASS SLOT / FRQ #"))
    out.append(_hline("", "END OF HEADER"))

    starts = np.searchsorted(ei, np.arange(e + 1), side="left") if m else np.zeros(e + 1, dtype=np.int64)
    empty_f = np.full(m, np.nan)
    empty_i = np.zeros(m, dtype=np.int64)
    cols = {
        s: [(vals.get(c, empty_f), llis.get(c, empty_i), ssis.get(c, empty_i)) for c in header.obs_types[s]]
        for s in systems
    }
    for k in range(e):
        w, isec, frac = _split_tow(int(wk[k]), float(tow[k]))
        y, mo, d, h, mi, sec = _calendar(w, isec)
        lo, hi = int(starts[k]), int(starts[k + 1])
        line = f"> {y:4d} {mo:02d} {d:02d} {h:02d} {mi:02d}{sec:3d}.{frac}  {int(flags[k]):1d}{hi - lo:3d}"
        if math.isfinite(clocks[k]):
            line += f"{'':6}{clocks[k]:15.12f}"
        out.append(line + "\n")
        for r in range(lo, hi):
            sv = str(sats[r])
            parts = [f"{sv:<3}"]
            for v, li, si in cols[sv[0]]:
                parts.append(_obs_field(float(v[r]), int(li[r]), int(si[r])))
            out.append("".join(parts).rstrip() + "\n")
    text = "".join(out).encode("ascii")
    return gzip.compress(text, mtime=0) if compress else text


def write_obs_data(
    path: str | Path,
    data: ObsData,
    *,
    program: str = "skyfactor",
    run_by: str = "",
    run_date_utc: _dt.datetime | None = None,
) -> None:
    """Write an :class:`ObsData` (e.g. from ``read_obs``) as RINEX 3.04; keywords as in :func:`write_obs`."""
    write_obs(
        path,
        data.header,
        data.week,
        data.tow_s,
        data.epoch_index,
        data.sat,
        data.obs,
        lli=data.lli,
        ssi=data.ssi,
        flag=data.flag,
        clock_offset_s=data.clock_offset_s,
        program=program,
        run_by=run_by,
        run_date_utc=run_date_utc,
    )


def obs_data_bytes(
    data: ObsData,
    *,
    program: str = "skyfactor",
    run_by: str = "",
    run_date_utc: _dt.datetime | None = None,
    compress: bool = False,
) -> bytes:
    """The RINEX 3.04 bytes of an :class:`ObsData` (what :func:`write_obs_data` writes)."""
    return obs_bytes(
        data.header, data.week, data.tow_s, data.epoch_index, data.sat, data.obs, lli=data.lli, ssi=data.ssi,
        flag=data.flag, clock_offset_s=data.clock_offset_s, program=program, run_by=run_by,
        run_date_utc=run_date_utc, compress=compress,
    )  # fmt: skip
