"""Solution files: RTKLIB-format ``.pos`` (so rtkplot and existing scripts read it) and the every-epoch CSV.

See ``ARCHITECTURE.md`` (CLI contract) for the columns. The ``.pos`` file lists solved epochs only, as RTKLIB
does; the CSV lists every input epoch with its status and reason.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ...errors import InputFileError
from ...estimation.solution import EpochStatus, Solution
from ...gnss.constants import WGS84_A_M, WGS84_E2
from ...gnss.epoch import MeasurementTable
from ...gnss.frames import ecef_to_llh
from ...gnss.rinex_obs import UnreadableEpoch

__all__ = ["CSV_COLUMNS", "PosFile", "read_pos", "write_pos", "write_solution_csv"]

CSV_COLUMNS = (
    "week,tow,status,reason,x_m,y_m,z_m,lat_deg,lon_deg,h_m,n_sats,cov_xx,cov_xy,cov_xz,cov_yy,cov_yz,cov_zz,"
    "gdop,pdop,hdop,vdop,tow_solution,chi2,chi2_threshold,n_iter"
).split(",")
"""Columns of the solution CSV: the contract's columns first, then extras; clock columns follow these."""


def _sqvar(v: float) -> float:
    """RTKLIB's signed square root of a covariance term."""
    return math.copysign(math.sqrt(abs(v)), v)


def write_pos(
    path: str | Path, solution: Solution, *, ecef: bool = True, header_lines: Sequence[str] = ()
) -> None:
    """Write solved epochs in RTKLIB's solution format (``Q = 5`` single point).

    With ``ecef`` the columns are ``week tow x y z Q ns sdx sdy sdz sdxy sdyz sdzx age ratio``; otherwise
    ``week tow lat lon h Q ns sdn sde sdu sdne sdeu sdun age ratio`` (degrees, ellipsoidal height).
    ``header_lines`` (without the leading ``%``) go on top, e.g. the options used.
    """
    out: list[str] = [f"% {line}".rstrip() for line in header_lines]
    out.append("%")
    if ecef:
        out.append(
            "%  GPST              x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   sdy(m)   sdz(m)"
            "  sdxy(m)  sdyz(m)  sdzx(m) age(s)  ratio"
        )
    else:
        out.append(
            "%  GPST                  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)"
            "  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio"
        )
    tow_sol = solution.solution_tow_s
    solved = np.flatnonzero(solution.ok)
    if not ecef:  # geodetic coordinates and ENU rotations of all solved epochs at once, each as on its own
        llh_ok = _ecef_to_llh_each(solution.p_ecef_m[solved])
        rot_ok = _rot_enu_ecef_each(llh_ok[:, 0], llh_ok[:, 1])
    for n_ok, i in enumerate(solved):
        p = solution.p_ecef_m[i]
        q = solution.cov_ecef_m2[i]
        week = int(solution.week[i])
        tow = float(tow_sol[i])
        if tow >= 604800.0:
            week, tow = week + 1, tow - 604800.0
        elif tow < 0.0:
            week, tow = week - 1, tow + 604800.0
        ns = int(solution.n_sats[i])
        if ecef:
            vals = (p[0], p[1], p[2])
            c = q
            coord = f"{vals[0]:14.4f} {vals[1]:14.4f} {vals[2]:14.4f}"
            sd = (c[0, 0], c[1, 1], c[2, 2], c[0, 1], c[1, 2], c[2, 0])
        else:
            llh = llh_ok[n_ok]
            r = rot_ok[n_ok]
            c = r @ q @ r.T  # ENU covariance; RTKLIB prints n, e, u
            coord = f"{np.rad2deg(llh[0]):14.9f} {np.rad2deg(llh[1]):14.9f} {llh[2]:10.4f}"
            sd = (c[1, 1], c[0, 0], c[2, 2], c[1, 0], c[0, 2], c[2, 1])
        sds = " ".join(f"{math.sqrt(max(v, 0.0)):8.4f}" for v in sd[:3])
        sdc = " ".join(f"{_sqvar(v):8.4f}" for v in sd[3:])
        out.append(f"{week:4d} {tow:10.3f} {coord} {5:3d} {ns:3d} {sds} {sdc} {0.0:6.2f} {0.0:6.1f}")
    from .outputs import atomic_write_text

    atomic_write_text(path, "\n".join(out) + "\n")  # a temporary file renamed when complete


def _ecef_to_llh_each(p_ecef_m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(N, 3) :func:`~skyfactor.gnss.frames.ecef_to_llh` of each row of ``p_ecef_m`` (N, 3) as if converted on
    its own, bit for bit: the same fixed-point iteration, each point stopping at its own convergence (the batched
    conversion stops all points together, which can move the last bits)."""
    p = np.asarray(p_ecef_m, dtype=np.float64).reshape(-1, 3)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    r2 = x * x + y * y
    zk = z.copy()
    v = np.full_like(r2, WGS84_A_M)
    active = np.ones(r2.shape[0], dtype=bool)
    for _ in range(12):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        zi = zk[idx]
        rr = np.sqrt(r2[idx] + zi * zi)
        sinp = np.divide(zi, rr, out=np.zeros_like(rr), where=rr > 0.0)
        vi = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sinp * sinp)
        z_next = z[idx] + vi * WGS84_E2 * sinp
        active[idx[np.abs(z_next - zi) < 1e-6]] = False
        zk[idx] = z_next
        v[idx] = vi
    lat = np.where(r2 > 1e-12, np.arctan(zk / np.sqrt(np.maximum(r2, 1e-300))), np.sign(z) * np.pi / 2.0)
    lon = np.where(r2 > 1e-12, np.arctan2(y, x), 0.0)
    h = np.sqrt(r2 + zk * zk) - v
    return np.stack([lat, lon, h], axis=-1)


def _rot_enu_ecef_each(
    lat_rad: npt.NDArray[np.float64], lon_rad: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """(N, 3, 3) :func:`~skyfactor.gnss.frames.rot_enu_ecef` of each ``(lat, lon)``, element for element."""
    sl, cl, so, co = np.sin(lat_rad), np.cos(lat_rad), np.sin(lon_rad), np.cos(lon_rad)
    r = np.zeros((lat_rad.shape[0], 3, 3))
    r[:, 0, 0], r[:, 0, 1] = -so, co
    r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = -sl * co, -sl * so, cl
    r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = cl * co, cl * so, sl
    return r


def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else repr(float(v))


def unreadable_row(u: UnreadableEpoch, n_columns: int) -> list[str]:
    """The CSV row of an input epoch that could not be read: its time when known, status ``unreadable`` and
    a reason naming the line; the other ``n_columns - 4`` fields empty."""
    week = "" if u.week is None else str(int(u.week))
    tow = "" if u.tow_s is None else repr(float(u.tow_s))
    return [week, tow, EpochStatus.UNREADABLE.value, f"line {u.line}: {u.reason}"] + [""] * (n_columns - 4)


def write_solution_csv(path: str | Path, solution: Solution, table: MeasurementTable | None = None) -> None:
    """Write every epoch (solved or not) with status, reason, position, covariance and DOPs (floats as repr).

    With ``table`` (the measurement table the solution was computed from), its unreadable input epochs are
    rows too, in file order, with status ``unreadable``.

    The file is written to a temporary file renamed over ``path`` when complete (never half-written).
    """
    from .outputs import atomic_open

    clock_cols = [f"clock_{s}_m" for s in solution.systems]
    tow_sol = solution.solution_tow_s
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*CSV_COLUMNS, *clock_cols])
        llh_all = ecef_to_llh(np.nan_to_num(solution.p_ecef_m))
        order = list(range(solution.n_epochs)) if table is None else table.file_order()
        ok_all = solution.ok  # a property computed from the statuses: once, not per row
        for i in order:
            if isinstance(i, UnreadableEpoch):
                w.writerow(unreadable_row(i, len(CSV_COLUMNS) + len(clock_cols)))
                continue
            ok = bool(ok_all[i])
            row: list[str] = [
                str(int(solution.week[i])),
                repr(float(solution.tow_s[i])),
                str(solution.status[i]),
            ]
            row.append(str(solution.reason[i]))
            if ok:
                p = solution.p_ecef_m[i]
                q = solution.cov_ecef_m2[i]
                llh = llh_all[i]
                row += [_fmt(p[0]), _fmt(p[1]), _fmt(p[2])]
                row += [_fmt(np.rad2deg(llh[0])), _fmt(np.rad2deg(llh[1])), _fmt(llh[2])]
                row.append(str(int(solution.n_sats[i])))
                row += [
                    _fmt(q[0, 0]),
                    _fmt(q[0, 1]),
                    _fmt(q[0, 2]),
                    _fmt(q[1, 1]),
                    _fmt(q[1, 2]),
                    _fmt(q[2, 2]),
                ]
                row += [_fmt(v) for v in solution.dops[i]]
                row.append(_fmt(tow_sol[i]))
            else:
                row += [""] * 6 + [str(int(solution.n_sats[i]))] + [""] * 6 + [""] * 4 + [""]
            row += [_fmt(solution.chi2[i]), _fmt(solution.chi2_threshold[i]), str(int(solution.n_iter[i]))]
            row += [_fmt(v) if ok else "" for v in solution.clock_m[i]]
            w.writerow(row)


@dataclass(frozen=True)
class PosFile:
    """Solutions read from an RTKLIB ``.pos`` file with ECEF or geodetic columns."""

    week: npt.NDArray[np.int64]
    """(N,) GPS week."""
    tow_s: npt.NDArray[np.float64]
    """(N,) solution time, GPST seconds of week."""
    p_ecef_m: npt.NDArray[np.float64]
    """(N, 3) ECEF position [m]."""
    q: npt.NDArray[np.int64]
    """(N,) solution quality flag (5 = single)."""
    ns: npt.NDArray[np.int64]
    """(N,) satellites used."""
    sd_m: npt.NDArray[np.float64]
    """(N, 6) the six standard-deviation columns as printed."""


def read_pos(path: str | Path) -> PosFile:
    """Read an RTKLIB ``.pos`` file in GPST week/tow time format, ECEF (``x-ecef``) or lat/lon/height."""
    from ...gnss.frames import llh_to_ecef

    p = Path(path)
    try:
        text = p.read_text(errors="replace")
    except OSError as exc:
        raise InputFileError(p, f"cannot read the solution file ({exc.strerror})") from None
    ecef = "x-ecef" in text
    rows: list[list[float]] = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.startswith("%"):
            continue
        parts = line.split()
        if len(parts) < 7:
            raise InputFileError(p, f"expected at least 7 columns (week tow x y z Q ns), got {len(parts)}", n)
        try:
            vals = [float(v) for v in parts[:15]]
        except ValueError:
            raise InputFileError(
                p, "non-numeric column; only GPST week/tow time format is supported", n
            ) from None
        rows.append(vals + [np.nan] * (15 - len(vals)))
    a = np.array(rows, dtype=np.float64).reshape(-1, 15)
    xyz = a[:, 2:5]
    if not ecef:
        llh = np.stack([np.deg2rad(a[:, 2]), np.deg2rad(a[:, 3]), a[:, 4]], axis=1)
        xyz = llh_to_ecef(llh)
    return PosFile(
        week=a[:, 0].astype(np.int64),
        tow_s=a[:, 1],
        p_ecef_m=xyz,
        q=a[:, 5].astype(np.int64),
        ns=a[:, 6].astype(np.int64),
        sd_m=a[:, 7:13],
    )
