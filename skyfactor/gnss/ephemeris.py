"""Satellite positions, velocities and clocks from broadcast ephemerides, vectorised over satellites.

The model follows RTKLIB (demo5 / EX 2.5 ``ephemeris.c``) so that single-point solutions can be compared
with RTKLIB's to the centimetre:

- GPS, Galileo, QZSS, BeiDou MEO/IGSO: IS-GPS-200 Table 20-IV with per-system constants
  (GM: GPS/QZSS 3.986005e14, Galileo and BeiDou 3.986004418e14 m^3/s^2; Earth rate: GPS/QZSS/Galileo
  7.2921151467e-5, BeiDou 7.292115e-5 rad/s); Kepler's equation by Newton's method (error < 1e-13 rad).
- BeiDou GEO (PRN 1-5 and 59-63, RTKLIB's rule): the orbit in the inertial-like frame with
  ``Omega = Omega0 + OmegaDot tk - OmegaE toe``, then ``p = Rz(OmegaE tk) Rx(-5 deg) p_inertial``.
- GLONASS: RK4 integration of the PZ-90 state (J2, centrifugal and Coriolis terms, luni-solar acceleration
  of the record held constant), steps of 60 s from the reference time.
- Clock: ``dt_sv = af0 + af1 tc + af2 tc^2 - 2 sqrt(mu a) e sin(E) / c^2``, no group delay (``tgd_s`` is
  returned separately: subtract ``c * tgd_s`` from the pseudorange of the given code).

Positions are at the transmission time in the ECEF frame of that time (no Earth-rotation correction for
the signal flight: the caller applies Sagnac). Velocities and clock drifts are the analytic time
derivatives of the same model (not RTKLIB's 1 ms forward difference, which differs by up to 0.3 mm/s).

Ephemeris selection (RTKLIB ``seleph``): the record of the satellite whose toe is nearest to the selection
time, within 7201 s (GPS, QZSS), 14400 s (Galileo, and only records with toe strictly before the selection
time), 21601 s (BeiDou), 1800 s (GLONASS); on a tie the later-transmitted record. Health is not a
selection criterion (like RTKLIB): an unhealthy selected record makes the satellite ``ok = False``.

Times are GPST: GPS week + seconds of week; time differences are formed as
``(week - toe_week) * 604800 + (tow - toe_s)``, which handles week crossovers without folding.

The records are packed into arrays once per NavData by :mod:`skyfactor.gnss.ephemeris_tables` (which also
holds the age limits and the URA mapping, re-exported here); the screening of neighbouring records is
:mod:`skyfactor.gnss.nav_screen`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .constants import (
    C_MPS,
    FREQ_E5B_HZ,
    FREQ_G1_HZ,
    FREQ_L1_HZ,
    FREQ_L2_HZ,
    FREQ_L5_HZ,
    SECONDS_PER_WEEK,
)
from .ephemeris_tables import (
    AUX,
    COS_BLOCK,
    GLO_EPH_STD_M,
    MAX_AGE_S,
    MAX_VAR_EPH_M2,
    PAR,
    SIN_BLOCK,
    PreparedTables,
    is_bds_geo,
    prepare_tables,
    ura_variance_m2,
)
from .navdata import KEPLER_SYSTEMS, GlonassEphemerides, NavData

__all__ = [
    "GLO_MAX_PROPAGATION_S",
    "MAX_AGE_S",
    "MAX_VAR_EPH_M2",
    "SatStates",
    "TgdModel",
    "is_bds_geo",
    "satellite_clock",
    "satellite_states",
    "select_ephemeris",
    "transmit_time",
    "ura_variance_m2",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

_KEPLER_STEP_STOP = 1e-8
_MAX_ITER_KEPLER = 30
_SIN_M5 = np.sin(np.deg2rad(-5.0))
_COS_M5 = np.cos(np.deg2rad(-5.0))

# GLONASS (ICD 5.1, as RTKLIB)
_GM_GLO = 3.9860044e14
_RE_GLO_M = 6378136.0
_J2_GLO = 1.0826257e-3
_OMEGA_E_GLO = 7.292115e-5
_GLO_STEP_S = 60.0
GLO_MAX_PROPAGATION_S = 86400.0
"""Longest GLONASS state propagation [s] (the selection uses at most 1800 s); beyond it the state is NaN."""
_FREQ_G2_HZ = 1246.0e6
_GAMMA_GLO = (FREQ_G1_HZ / _FREQ_G2_HZ) ** 2


class TgdModel(enum.Enum):
    """Which record's group delay ``tgd_s`` comes from."""

    RTKLIB = "rtklib"
    """As RTKLIB pntpos: the satellite's first record in transmission-time order; Galileo E1 always uses
    BGD(E1, E5b), whatever the data source of the selected record."""
    SELECTED = "selected"
    """From the selected record; Galileo E1 uses BGD(E1, E5a) for F/NAV records, BGD(E1, E5b) otherwise."""


@dataclass(frozen=True)
class SatStates:
    """Satellite states at the requested times, ``(N,)`` arrays aligned with the requested satellites.

    Values are NaN where no ephemeris was found; they are computed (but ``ok`` is False) for unhealthy ones.
    """

    p_sv_ecef_m: FloatArray
    """Position at transmission, ECEF frame of the transmission time [m], ``(N, 3)``."""
    v_sv_ecef_mps: FloatArray
    """Velocity in ECEF [m/s], ``(N, 3)``."""
    dt_sv_s: FloatArray
    """Clock bias including the relativistic correction, without group delay [s], ``(N,)``."""
    ddt_sv_sps: FloatArray
    """Clock drift including the relativistic rate [s/s], ``(N,)``."""
    tgd_s: FloatArray
    """Group delay of the requested code [s]: corrected pseudorange ``P - c * tgd_s``; NaN if unknown."""
    var_eph_m2: FloatArray
    """Ephemeris variance from URA / SISA (RTKLIB's mapping) [m^2], ``(N,)``."""
    ok: BoolArray
    """An ephemeris was found within its age limit, it is healthy and its accuracy is usable."""
    reason: npt.NDArray[np.str_]
    """``''`` when ok, else ``'no_ephemeris'``, ``'stale'``, ``'unhealthy'``, ``'bad_accuracy'``,
    ``'unsupported'``, ``'invalid_state'`` (the state is not finite: a time far outside the record's use)
    (``'<U16'``)."""
    eph_index: IntArray
    """Index of the record used in its system's table (``nav.kepler[sys]`` or ``nav.glonass``), -1 none."""


# ----------------------------------------------------------------------------------------------------------
# Selection
# ----------------------------------------------------------------------------------------------------------
_SUPPORTED = (*KEPLER_SYSTEMS, "R")
_REASONS = np.array(
    ["", "no_ephemeris", "stale", "unhealthy", "bad_accuracy", "unsupported", "invalid_state"], dtype="<U16"
)


def _sats_1d(sats: npt.ArrayLike) -> npt.NDArray[np.str_]:
    return np.asarray(sats, dtype="<U3").reshape(-1)


def _times_1d(values: npt.ArrayLike, n: int, what: str) -> FloatArray:
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 0:
        return np.full(n, float(a))
    a = a.reshape(-1)
    if a.shape[0] != n:
        raise ValueError(f"{what}: expected {n} values aligned with the satellites, got {a.shape[0]}")
    return a


def _select(prep: PreparedTables, sats: npt.NDArray[np.str_], t_rel: FloatArray) -> tuple[IntArray, IntArray]:
    """Global record index (-1 none) and status (0 selected, 1 no records, 2 none within the age limit)."""
    get = prep.rows.get
    last = len(prep.sel_lo) - 1
    rows = np.fromiter((get(s, last) for s in sats.tolist()), dtype=np.int64, count=sats.shape[0])
    dt = t_rel[:, None] - prep.sel_toe_rel[rows]
    valid = (dt >= prep.sel_lo[rows][:, None]) & (dt <= prep.sel_hi[rows][:, None])
    adt = np.where(valid, np.abs(dt), np.inf)
    width = adt.shape[1]
    j = (width - 1) - np.argmin(adt[:, ::-1], axis=1)  # nearest toe; on a tie the later record
    found = valid[np.arange(sats.shape[0]), j]
    glob = np.where(found, prep.sel_rec[rows, j], -1)
    status = np.where(found, 0, np.where(rows == last, 1, 2))
    return glob, status


def _to_local(prep: PreparedTables, glob: IntArray) -> IntArray:
    return prep.g2l[glob]


def _to_global(prep: PreparedTables, sats: npt.NDArray[np.str_], local: IntArray) -> IntArray:
    glob = np.full(local.shape, -1, dtype=np.int64)
    letters = sats.astype("<U1")
    for s in set(letters.tolist()):
        m = (letters == s) & (local >= 0)
        if s == "R":
            size, base = (len(prep.glo) if prep.glo is not None else 0), prep.n_kep
        else:
            size, base = prep.kep_count.get(s, 0), prep.kep_base.get(s, 0)
        if np.any(local[m] >= size):
            raise ValueError(f"eph_index out of range for system {s!r} ({size} records)")
        glob[m] = local[m] + base
    return glob


def _resolve(
    nav: NavData,
    sats: npt.ArrayLike,
    week: int,
    t_tow_s: npt.ArrayLike,
    t_sel_tow_s: npt.ArrayLike | None,
    eph_index: npt.ArrayLike | None,
) -> tuple[PreparedTables, npt.NDArray[np.str_], FloatArray, IntArray, IntArray]:
    """Prepared tables, sats, times relative to week0, global record index and selection status."""
    prep = prepare_tables(nav)
    s = _sats_1d(sats)
    n = s.shape[0]
    shift = (int(week) - prep.week0) * SECONDS_PER_WEEK
    t_rel = _times_1d(t_tow_s, n, "t_tx_tow_s") + shift
    if eph_index is not None:
        local = np.asarray(eph_index, dtype=np.int64).reshape(-1)
        if local.shape[0] != n:
            raise ValueError(
                f"eph_index: expected {n} values aligned with the satellites, got {local.shape[0]}"
            )
        glob = _to_global(prep, s, local)
        status = np.where(glob >= 0, 0, 1)
    else:
        t_sel = t_rel if t_sel_tow_s is None else _times_1d(t_sel_tow_s, n, "t_sel_tow_s") + shift
        glob, status = _select(prep, s, t_sel)
    return prep, s, t_rel, glob, status


def select_ephemeris(nav: NavData, sats: npt.ArrayLike, week: int, tow_s: npt.ArrayLike) -> IntArray:
    """Index of the record used for each satellite at ``(week, tow_s)`` (RTKLIB's ``seleph``), -1 none.

    The index points into the satellite's system table: ``nav.kepler[sat[0]]`` or ``nav.glonass``.
    """
    prep, _, _, glob, _ = _resolve(nav, sats, week, tow_s, None, None)
    return _to_local(prep, glob)


# ----------------------------------------------------------------------------------------------------------
# Clock polynomial and transmission time
# ----------------------------------------------------------------------------------------------------------
def satellite_clock(
    nav: NavData,
    sats: npt.ArrayLike,
    week: int,
    t_tx_tow_s: npt.ArrayLike,
    eph_index: npt.ArrayLike | None = None,
    *,
    t_sel_tow_s: npt.ArrayLike | None = None,
) -> FloatArray:
    """Satellite clock polynomial [s] (no relativistic term, no group delay), RTKLIB's ``ephclk``.

    ``t_tx_tow_s`` is the transmission time read on the satellite clock (``t_rx - P / c``); the polynomial
    is evaluated at GPST ``t = t_sv - dt`` found by two fixed-point steps, as RTKLIB does. The record is
    selected at ``t_sel_tow_s`` (default: ``t_tx_tow_s``) unless ``eph_index`` gives it. NaN where none.
    """
    prep, s, t_rel, glob, _ = _resolve(nav, sats, week, t_tx_tow_s, t_sel_tow_s, eph_index)
    out = np.full(s.shape[0], np.nan)
    mk = (glob >= 0) & (glob < prep.n_kep)
    if mk.any():
        p = prep.par[:, glob[mk]]
        ts = t_rel[mk] - p[PAR["toc_rel"]]
        f0, f1, f2 = p[PAR["af0"]], p[PAR["af1"]], p[PAR["af2"]]
        tt = ts
        for _ in range(2):
            tt = ts - (f0 + f1 * tt + f2 * tt * tt)
        out[mk] = f0 + f1 * tt + f2 * tt * tt
    mg = glob >= prep.n_kep
    if prep.glo is not None and mg.any():
        gi = glob[mg] - prep.n_kep
        ts = t_rel[mg] - prep.glo_toe_rel[gi]
        taun, gamn = prep.glo.tau_n_s[gi], prep.glo.gamma_n[gi]
        tt = ts
        for _ in range(2):
            tt = ts - (-taun + gamn * tt)
        out[mg] = -taun + gamn * tt
    return out


def transmit_time(
    nav: NavData, sats: npt.ArrayLike, week: int, t_rx_tow_s: npt.ArrayLike, pr_m: npt.ArrayLike
) -> FloatArray:
    """Signal transmission time [GPST seconds of ``week``], RTKLIB's way (``satposs``).

    ``t = t_rx - P / c`` (the satellite clock reading), then ``t -= dt_sv(t)`` with the clock polynomial of
    the record selected at the reception time. ``t_rx_tow_s`` is a scalar or one value per satellite (so
    many epochs can go in one call). NaN where no ephemeris.
    """
    s = _sats_1d(sats)
    n = s.shape[0]
    t_rx = _times_1d(t_rx_tow_s, n, "t_rx_tow_s")
    t_sv = t_rx - _times_1d(pr_m, n, "pr_m") / C_MPS
    return t_sv - satellite_clock(nav, s, week, t_sv, t_sel_tow_s=t_rx)


# ----------------------------------------------------------------------------------------------------------
# States
# ----------------------------------------------------------------------------------------------------------
def _kepler_states(
    p: FloatArray, geo: BoolArray, ome: FloatArray, tk: FloatArray, tc: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Positions and velocities ``(3, M)``, clock with relativity and drift ``(M,)`` of records ``p``."""
    e = p[PAR["e"]]
    n = p[PAR["n"]]
    m = p[PAR["m0"]] + n * tk
    ea = m + e * np.sin(m)  # first-order start
    for it in range(_MAX_ITER_KEPLER):
        step = (ea - e * np.sin(ea) - m) / (1.0 - e * np.cos(ea))
        ea -= step
        # Newton converges quadratically: after a step below 1e-8 rad the error is below 1e-16 rad (e < 0.6),
        # tighter than RTKLIB's stopping rule (last step below 1e-13 rad)
        if it >= 1 and not (np.abs(step) > _KEPLER_STEP_STOP).any():
            break
    sin_e = np.sin(ea)
    cos_e = np.cos(ea)
    den = 1.0 - e * cos_e
    e_dot = n / den
    sq = p[PAR["sqrt1me2"]]
    phi = np.arctan2(sq * sin_e, cos_e - e) + p[PAR["omega"]]
    phi_dot = sq * e_dot / den
    s2 = np.sin(2.0 * phi)
    c2 = np.cos(2.0 * phi)
    cs, cc = p[SIN_BLOCK], p[COS_BLOCK]
    corr = cs * s2 + cc * c2  # (du, dr, di)
    dcorr = (2.0 * phi_dot) * (cs * c2 - cc * s2)
    u = phi + corr[0]
    r = p[PAR["a"]] * den + corr[1]
    inc = p[PAR["i0"]] + p[PAR["idot"]] * tk + corr[2]
    u_dot = phi_dot + dcorr[0]
    r_dot = p[PAR["ae"]] * sin_e * e_dot + dcorr[1]
    i_dot = p[PAR["idot"]] + dcorr[2]
    om_rate = p[PAR["omega_rate"]]
    ang = np.empty((3, tk.shape[0]))
    ang[0] = u
    ang[1] = p[PAR["omega_base"]] + om_rate * tk
    ang[2] = inc
    sa, ca = np.sin(ang), np.cos(ang)
    su, so, si = sa
    cu, co, ci = ca
    xo, yo = r * cu, r * su
    xo_dot = r_dot * cu - (r * u_dot) * su
    yo_dot = r_dot * su + (r * u_dot) * cu
    yci = yo * ci
    pos = np.empty((3, tk.shape[0]))
    vel = np.empty((3, tk.shape[0]))
    pos[0] = xo * co - yci * so
    pos[1] = xo * so + yci * co
    pos[2] = yo * si
    ysi_idot = yo * si * i_dot
    yd_ci = yo_dot * ci
    vel[0] = xo_dot * co - yd_ci * so + ysi_idot * so - pos[1] * om_rate
    vel[1] = xo_dot * so + yd_ci * co - ysi_idot * co + pos[0] * om_rate
    vel[2] = yo_dot * si + yci * i_dot
    if geo.any():
        gi = np.flatnonzero(geo)
        _geo_rotate(pos, vel, gi, ome[gi], tk[gi])
    af1, af2, rel = p[PAR["af1"]], p[PAR["af2"]], p[PAR["rel"]]
    dts = p[PAR["af0"]] + (af1 + af2 * tc) * tc - rel * sin_e
    ddts = af1 + 2.0 * af2 * tc - rel * cos_e * e_dot
    return pos, vel, dts, ddts


def _geo_rotate(pos: FloatArray, vel: FloatArray, gi: IntArray, ome: FloatArray, tk: FloatArray) -> None:
    """BeiDou GEO, in place on columns ``gi`` of ``(3, M)`` arrays: ``p = Rz(OmegaE tk) Rx(-5 deg) p_g``."""
    p0, p1, p2 = pos[:, gi]
    v0, v1, v2 = vel[:, gi]
    q1 = p1 * _COS_M5 + p2 * _SIN_M5
    w1 = v1 * _COS_M5 + v2 * _SIN_M5
    th = ome * tk
    s, c = np.sin(th), np.cos(th)
    x = p0 * c + q1 * s
    y = q1 * c - p0 * s
    pos[0, gi] = x
    pos[1, gi] = y
    pos[2, gi] = p2 * _COS_M5 - p1 * _SIN_M5
    vel[0, gi] = v0 * c + w1 * s + ome * y
    vel[1, gi] = w1 * c - v0 * s - ome * x
    vel[2, gi] = v2 * _COS_M5 - v1 * _SIN_M5


def _glonass_deriv(x: FloatArray, acc: FloatArray) -> FloatArray:
    """PZ-90 equations of motion (ICD A.3.1.2 with RTKLIB's fix), state ``(M, 6)``."""
    r2 = np.sum(x[:, :3] ** 2, axis=1)
    r3 = r2 * np.sqrt(r2)
    omg2 = _OMEGA_E_GLO**2
    a = 1.5 * _J2_GLO * _GM_GLO * _RE_GLO_M**2 / r2 / r3
    b = 5.0 * x[:, 2] ** 2 / r2
    c = -_GM_GLO / r3 - a * (1.0 - b)
    out = np.empty_like(x)
    out[:, :3] = x[:, 3:]
    out[:, 3] = (c + omg2) * x[:, 0] + 2.0 * _OMEGA_E_GLO * x[:, 4] + acc[:, 0]
    out[:, 4] = (c + omg2) * x[:, 1] - 2.0 * _OMEGA_E_GLO * x[:, 3] + acc[:, 1]
    out[:, 5] = (c - 2.0 * a) * x[:, 2] + acc[:, 2]
    return out


def _glonass_states(
    g: GlonassEphemerides, gi: IntArray, tk: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """RK4 from the reference state in steps of at most 60 s (RTKLIB's ``geph2pos``), ``(M, 3)`` outputs.

    The number of steps is fixed beforehand (``ceil(max |tk| / 60 s)``); a propagation time that is not finite
    or longer than :data:`GLO_MAX_PROPAGATION_S` gives NaN states instead of a run without end.
    """
    usable = np.isfinite(tk) & (np.abs(tk) <= GLO_MAX_PROPAGATION_S)
    tk = np.where(usable, tk, np.nan)
    x = np.concatenate([g.p_ecef_m[gi], g.v_ecef_mps[gi]], axis=1)
    acc = g.a_ecef_mps2[gi]
    remaining = np.where(usable, tk, 0.0)
    n_steps = int(np.ceil(np.max(np.abs(remaining), initial=0.0) / _GLO_STEP_S)) + 1
    for _ in range(n_steps):
        active = np.abs(remaining) > 1e-9
        if not active.any():
            break
        h = np.where(active, np.clip(remaining, -_GLO_STEP_S, _GLO_STEP_S), 0.0)
        hc = h[:, None]
        k1 = _glonass_deriv(x, acc)
        k2 = _glonass_deriv(x + k1 * hc / 2.0, acc)
        k3 = _glonass_deriv(x + k2 * hc / 2.0, acc)
        k4 = _glonass_deriv(x + k3 * hc, acc)
        x = x + (k1 + 2.0 * k2 + 2.0 * k3 + k4) * hc / 6.0
        remaining = remaining - h
    x[~usable] = np.nan
    with np.errstate(invalid="ignore"):
        dts = -g.tau_n_s[gi] + g.gamma_n[gi] * tk
    return x[:, :3], x[:, 3:], dts, np.where(usable, g.gamma_n[gi], np.nan)


def _tgd_for_codes(
    letters: list[str], codes: list[str], tgd1: FloatArray, tgd2: FloatArray, e1: FloatArray
) -> FloatArray:
    """Group delay per satellite for its observation code (see :attr:`SatStates.tgd_s`).

    GPS / QZSS: TGD on band 1, ``(f1/f2)^2`` TGD on band 2; Galileo: the E1 BGD on band 1, ``(f1/f5a)^2`` BGD
    E1-E5a on band 5, ``(f1/f5b)^2`` BGD E1-E5b on band 7; BeiDou: TGD1 on band 2, TGD2 on band 7, 0 on band 6;
    GLONASS band 1: its delay; NaN for other combinations. Decided per (system, band) pair, not per record.
    """
    g12 = (FREQ_L1_HZ / FREQ_L2_HZ) ** 2
    e1e5a = (FREQ_L1_HZ / FREQ_L5_HZ) ** 2
    e1e5b = (FREQ_L1_HZ / FREQ_E5B_HZ) ** 2
    out = np.full(len(letters), np.nan)
    if not letters:
        return out
    pair = np.char.add(np.asarray(letters, dtype="<U1"), _bands(codes))
    rules: dict[str, tuple[FloatArray | None, float]] = {
        "G1": (tgd1, 1.0), "G2": (tgd1, g12), "J1": (tgd1, 1.0), "J2": (tgd1, g12),
        "E1": (e1, 1.0), "E5": (tgd1, e1e5a), "E7": (tgd2, e1e5b),
        "C2": (tgd1, 1.0), "C7": (tgd2, 1.0), "C6": (None, 0.0), "R1": (tgd1, 1.0),
    }  # fmt: skip
    for key in np.unique(pair).tolist():
        rule = rules.get(key)
        if rule is None:
            continue
        rows = pair == key
        src, factor = rule
        if src is None:
            out[rows] = 0.0
        elif factor == 1.0:
            out[rows] = src[rows]
        else:
            out[rows] = factor * src[rows]
    return out


def _bands(codes: list[str]) -> npt.NDArray[np.str_]:
    """The band character ``c[1:2]`` of each code, computed once per distinct code."""
    uniq = {c: c[1:2] for c in set(codes)}
    return np.asarray([uniq[c] for c in codes], dtype="<U1")


def satellite_states(
    nav: NavData,
    sats: npt.ArrayLike,
    week: int,
    t_tx_tow_s: npt.ArrayLike,
    *,
    code: npt.ArrayLike | None = None,
    t_sel_tow_s: npt.ArrayLike | None = None,
    eph_index: npt.ArrayLike | None = None,
    tgd_model: TgdModel = TgdModel.RTKLIB,
) -> SatStates:
    """States of ``sats`` at their transmission times ``(week, t_tx_tow_s)`` [GPST].

    Args:
        nav: navigation data from :func:`~skyfactor.gnss.rinex_nav.read_nav`.
        sats: satellite ids ``(N,)``; several epochs may go in one call (pass ``t_tx_tow_s`` per satellite).
        week: GPS week that the times count from (values may exceed a week or be negative).
        t_tx_tow_s: transmission time (GPST, e.g. from :func:`transmit_time`), scalar or ``(N,)``.
        code: RINEX observation code per satellite (``'C1C'``, ``'C2I'``...) for ``tgd_s``; default
            L1 C/A (GPS, QZSS), E1 (Galileo), B1I (BeiDou), G1 (GLONASS).
        t_sel_tow_s: time at which to select the record (RTKLIB selects at the reception time); default
            ``t_tx_tow_s``.
        eph_index: record indices from :func:`select_ephemeris`, to skip the selection.
        tgd_model: which record the group delay comes from (:class:`TgdModel`).
    """
    prep, s, t_rel, glob, status = _resolve(nav, sats, week, t_tx_tow_s, t_sel_tow_s, eph_index)
    n = s.shape[0]
    n_kep = prep.n_kep
    mk = (glob >= 0) & (glob < n_kep)
    sfx = "_rtk" if tgd_model is TgdModel.RTKLIB else "_sel"
    rows = [AUX["var"], AUX["bad"], AUX["tgd1" + sfx], AUX["tgd2" + sfx], AUX["e1" + sfx], AUX["dflt" + sfx]]
    if mk.all():
        pos3, vel3, dts, ddts, aux = _kepler_block(prep, glob, t_rel)
        pos, vel = np.ascontiguousarray(pos3.T), np.ascontiguousarray(vel3.T)
        var, bad_f, t1, t2, e1, dflt = aux[rows]
    else:
        pos = np.full((n, 3), np.nan)
        vel = np.full((n, 3), np.nan)
        dts, ddts = np.full(n, np.nan), np.full(n, np.nan)
        var, bad_f, t1, t2, e1, dflt = np.full((6, n), np.nan)
        if mk.any():
            pk, vk, dk, ddk, aux = _kepler_block(prep, glob[mk], t_rel[mk])
            pos[mk], vel[mk], dts[mk], ddts[mk] = pk.T, vk.T, dk, ddk
            var[mk], bad_f[mk], t1[mk], t2[mk], e1[mk], dflt[mk] = aux[rows]
        mg = glob >= n_kep
        glo = prep.glo
        if glo is not None and mg.any():
            gi = glob[mg] - n_kep
            tk = t_rel[mg] - prep.glo_toe_rel[gi]
            pos[mg], vel[mg], dts[mg], ddts[mg] = _glonass_states(glo, gi, tk)
            var[mg] = GLO_EPH_STD_M**2
            h = glo.health[gi]
            bad_f[mg] = (((h & 9) != 0) | (((h >> 1) & 3) == 2)).astype(np.float64)
            ti = _first_glonass(glo, gi) if tgd_model is TgdModel.RTKLIB else gi
            t1[mg] = dflt[mg] = -glo.dtau_n_s[ti] / (_GAMMA_GLO - 1.0)
            t2[mg] = e1[mg] = 0.0
    if code is None:
        tgd = dflt
    else:
        codes = np.asarray(code, dtype=str).reshape(-1)
        if codes.shape[0] == 1 and n != 1:
            codes = np.full(n, codes[0])
        if codes.shape[0] != n:
            raise ValueError(f"code: expected {n} values aligned with the satellites, got {codes.shape[0]}")
        tgd = _tgd_for_codes(s.astype("<U1").tolist(), codes.tolist(), t1, t2, e1)
    bad = bad_f > 0.5
    found = status == 0
    finite = np.isfinite(pos).all(axis=1) & np.isfinite(dts)
    ok = found & ~bad & (var <= MAX_VAR_EPH_M2) & finite
    why = status.copy()  # 0 found, 1 no records, 2 stale
    if not ok.all():
        why[found & ~bad & ~ok] = 4
        why[found & ~bad & (var <= MAX_VAR_EPH_M2) & ~finite] = 6
        why[found & bad] = 3
        for k in np.flatnonzero(status == 1).tolist():
            if s[k][:1] not in _SUPPORTED:
                why[k] = 5
    return SatStates(
        p_sv_ecef_m=pos,
        v_sv_ecef_mps=vel,
        dt_sv_s=dts,
        ddt_sv_sps=ddts,
        tgd_s=tgd,
        var_eph_m2=var,
        ok=ok,
        reason=_REASONS[why],
        eph_index=prep.g2l[glob],
    )


def _kepler_block(
    prep: PreparedTables, gi: IntArray, t_rel: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    p = prep.par[:, gi]
    aux = prep.aux[:, gi]
    tk = t_rel - p[PAR["toe_rel"]]
    tc = t_rel - p[PAR["toc_rel"]]
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite time gives NaN: 'invalid_state'
        pos, vel, dts, ddts = _kepler_states(p, aux[AUX["geo"]] > 0.5, aux[AUX["ome"]], tk, tc)
    return pos, vel, dts, ddts, aux


def _first_glonass(g: GlonassEphemerides, gi: IntArray) -> IntArray:
    """RTKLIB's gettgd for GLONASS: the satellite's first record (in frame-time order)."""
    tof = g.tof_week * SECONDS_PER_WEEK + g.tof_s
    out = np.empty(gi.shape, dtype=np.int64)
    for k, sat in enumerate(g.sat[gi].tolist()):
        cand = np.flatnonzero(g.sat == sat)
        out[k] = cand[np.argmin(tof[cand])]
    return out
