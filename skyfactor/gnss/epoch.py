"""Epoch records: per receiver epoch, the satellites with their pseudorange, Doppler, C/N0 and satellite states.

The layout is decided once (structure of arrays):

- :class:`MeasurementTable` holds every satellite record of a whole recording, flattened, records of one epoch
  contiguous, with ``epoch_start`` offsets; estimators that batch across epochs (WLS) use it directly.
- :class:`Epoch` is one epoch's view of the table; a recording is an iterator of epochs.

Satellite states are computed the way RTKLIB's ``satposs`` does: transmission time ``t = t_rx - P / c``,
satellite clock polynomial at ``t``, ``t -= dt_sv``, then orbit and clock (with the relativistic term) at ``t``.
Everything is vectorised over all records of the file at once.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .constants import C_MPS, FREQ_B1C_HZ, FREQ_B1I_HZ, FREQ_G1_HZ, FREQ_G1_STEP_HZ, FREQ_L1_HZ
from .ephemeris import satellite_clock, satellite_states
from .navdata import NavData
from .obsdata import ObsData, UnreadableEpoch, select_signal

__all__ = [
    "RTKLIB_MAX_PRN",
    "Epoch",
    "MeasurementTable",
    "build_measurements",
    "carrier_frequency_hz",
    "glonass_channels",
]

RTKLIB_MAX_PRN: dict[str, int] = {"G": 32, "R": 27, "E": 36, "C": 50, "J": 10, "S": 58, "I": 14}
"""Highest PRN per system that RTKLIB EX 2.5 processes (``MAXPRN*`` in rtklib.h; QZSS J01-J10, SBAS S20-S58).

The default of :func:`build_measurements`, so that solutions match RTKLIB's. It leaves out the BeiDou-3 GEOs
C59-C62 (a known RTKLIB limitation); pass ``max_prn={"C": 63}`` (CLI ``--max-prn C=63``) to use them.
"""

FloatArray = npt.NDArray[np.float64]


def carrier_frequency_hz(
    system: npt.NDArray[np.str_], code: npt.NDArray[np.str_], glo_channel: npt.ArrayLike | None = None
) -> FloatArray:
    """Carrier frequency [Hz] of each record's pseudorange code (band digit of the RINEX 3 code).

    Covers the single-frequency signals skyfactor selects: GPS/QZSS/SBAS L1, Galileo E1, BeiDou B1I (``C2x``)
    and B1C (``C1x``), GLONASS G1 with its FDMA channel. Unknown combinations give 0 (such records are unusable).
    """
    sys_arr = np.asarray(system)
    code_arr = np.asarray(code)
    width = code_arr.dtype.itemsize // 4 if code_arr.dtype.kind == "U" else 0
    if code_arr.size and code_arr.ndim == 1 and width >= 2:  # the second character of each code, as c[1:2]
        band = np.ascontiguousarray(code_arr, dtype=f"<U{width}").view("<U1").reshape(-1, width)[:, 1]
    else:
        band = np.array([c[1:2] for c in code_arr]) if code_arr.size else np.zeros(0, dtype="<U1")
    f = np.zeros(sys_arr.shape, dtype=np.float64)
    l1 = np.isin(sys_arr, ["G", "E", "J", "S"]) & (band == "1")
    f[l1] = FREQ_L1_HZ
    f[(sys_arr == "C") & (band == "2")] = FREQ_B1I_HZ
    f[(sys_arr == "C") & (band == "1")] = FREQ_B1C_HZ
    glo = (sys_arr == "R") & (band == "1")
    if np.any(glo):
        k = np.zeros(sys_arr.shape) if glo_channel is None else np.asarray(glo_channel, dtype=np.float64)
        f[glo] = FREQ_G1_HZ + np.nan_to_num(k[glo], nan=0.0) * FREQ_G1_STEP_HZ
    return f


def glonass_channels(
    sat: npt.NDArray[np.str_], nav: NavData, header_slots: dict[str, int] | None = None
) -> FloatArray:
    """FDMA channel k of each GLONASS record (NaN for other systems and where no source gives one).

    As RTKLIB's ``sat2freq``: the channel of the satellite's first navigation record, else the observation
    header's ``GLONASS SLOT / FRQ #`` (RINEX 3; RINEX 2 headers have none), else none. A satellite without
    a navigation record has no usable state anyway, so the channel of every usable record comes from the
    navigation file; the header slot is kept for tools that look at records without ephemerides.
    """
    sat_arr = np.asarray(sat).astype(str)
    k = np.full(sat_arr.shape, np.nan)
    slots = header_slots or {}
    from_nav: dict[str, int] = {}
    glo = nav.glonass
    if glo is not None:
        for s_nav, ch in zip(glo.sat.tolist(), glo.freq_channel.tolist(), strict=True):
            from_nav.setdefault(str(s_nav), int(ch))
    for s in np.unique(sat_arr[np.char.startswith(sat_arr, "R")]) if sat_arr.size else ():
        ch = from_nav.get(str(s), slots.get(str(s)))
        if ch is not None:
            k[sat_arr == s] = float(ch)
    return k


_RECORD_FIELDS = (
    "sat", "system", "code", "freq_hz", "pr_m", "dop_hz", "cn0_dbhz", "p_sv_ecef_m", "v_sv_ecef_mps", "dt_sv_s",
    "ddt_sv_sps", "tgd_s", "var_eph_m2", "sv_ok", "sv_reason",
)  # fmt: skip
"""Per-record fields shared by :class:`MeasurementTable` (all records) and :class:`Epoch` (one epoch's slice)."""


@dataclass(frozen=True)
class MeasurementTable:
    """All satellite records of a recording (M records over E epochs), records of one epoch contiguous.

    Satellite states are at the signal transmission time, in the ECEF frame of that time (not rotated for
    Earth rotation: the measurement equation carries the Sagnac term).
    """

    week: npt.NDArray[np.int64]
    """(E,) GPS week of each receiver epoch."""
    tow_s: FloatArray
    """(E,) receiver epoch, GPST seconds of week, as written in the observation file."""
    flag: npt.NDArray[np.int8]
    """(E,) RINEX epoch flag (0 ok, 1 power failure before the epoch)."""
    line: npt.NDArray[np.int64]
    """(E,) line of the epoch header in the observation file."""
    epoch_start: npt.NDArray[np.int64]
    """(E + 1,) offsets: records of epoch ``i`` are ``epoch_start[i]:epoch_start[i + 1]``."""
    epoch_index: npt.NDArray[np.int64]
    """(M,) epoch of each record."""
    sat: npt.NDArray[np.str_]
    """(M,) RINEX 3 satellite id."""
    system: npt.NDArray[np.str_]
    """(M,) system letter."""
    code: npt.NDArray[np.str_]
    """(M,) RINEX 3 code of the pseudorange used ('' when none)."""
    freq_hz: FloatArray
    """(M,) carrier frequency of that signal [Hz]."""
    pr_m: FloatArray
    """(M,) raw pseudorange [m] (NaN when missing)."""
    dop_hz: FloatArray
    """(M,) Doppler [Hz], positive for an approaching satellite (NaN when missing)."""
    cn0_dbhz: FloatArray
    """(M,) carrier-to-noise density [dB-Hz] (NaN when missing)."""
    p_sv_ecef_m: FloatArray
    """(M, 3) satellite position at transmission [m]."""
    v_sv_ecef_mps: FloatArray
    """(M, 3) satellite velocity [m/s]."""
    dt_sv_s: FloatArray
    """(M,) satellite clock bias incl. relativistic term [s] (no group delay)."""
    ddt_sv_sps: FloatArray
    """(M,) satellite clock drift [s/s]."""
    tgd_s: FloatArray
    """(M,) satellite group delay of the signal used [s]; corrected pseudorange = P - c tgd."""
    var_eph_m2: FloatArray
    """(M,) ephemeris variance [m^2]."""
    sv_ok: npt.NDArray[np.bool_]
    """(M,) the record is usable: pseudorange present, ephemeris found, healthy."""
    sv_reason: npt.NDArray[np.str_]
    """(M,) why a record is unusable ('' when usable)."""
    unreadable: tuple[UnreadableEpoch, ...] = ()
    """Observation epochs the reader could not use, in file order; not among the E epochs, but every output
    lists them (status ``unreadable``) in file order, see :meth:`file_order`."""

    @property
    def n_epochs(self) -> int:
        """Number of receiver epochs E."""
        return int(self.week.shape[0])

    def file_order(self) -> list[int | UnreadableEpoch]:
        """Every input epoch in file order: an index into the E epochs, or an unreadable epoch.

        The two kinds are merged by the line of their epoch header (``line`` and ``UnreadableEpoch.line``).
        """
        if not self.unreadable:
            return list(range(self.n_epochs))
        keyed = [(int(self.line[i]), 1, i) for i in range(self.n_epochs)]
        keyed += [(u.line, 0, k) for k, u in enumerate(self.unreadable)]
        keyed.sort()
        return [self.unreadable[k] if kind == 0 else k for _, kind, k in keyed]

    @property
    def pr_corr_m(self) -> FloatArray:
        """(M,) pseudorange corrected for the satellite group delay, ``P - c tgd`` [m]."""
        return np.asarray(self.pr_m - C_MPS * self.tgd_s)

    def epoch(self, i: int) -> Epoch:
        """The view of epoch ``i``."""
        s = slice(int(self.epoch_start[i]), int(self.epoch_start[i + 1]))
        per_record = {name: getattr(self, name)[s] for name in _RECORD_FIELDS}
        return Epoch(
            index=i, week=int(self.week[i]), tow_s=float(self.tow_s[i]), flag=int(self.flag[i]), **per_record
        )

    def __iter__(self) -> Iterator[Epoch]:
        return (self.epoch(i) for i in range(self.n_epochs))


@dataclass(frozen=True)
class Epoch:
    """One receiver epoch: N satellite records (arrays of shape (N,) or (N, 3); units as in MeasurementTable)."""

    index: int
    """Position of the epoch in its recording."""
    week: int
    """GPS week."""
    tow_s: float
    """Receiver epoch, GPST seconds of week."""
    flag: int
    """RINEX epoch flag."""
    sat: npt.NDArray[np.str_]
    system: npt.NDArray[np.str_]
    code: npt.NDArray[np.str_]
    freq_hz: FloatArray
    pr_m: FloatArray
    dop_hz: FloatArray
    cn0_dbhz: FloatArray
    p_sv_ecef_m: FloatArray
    v_sv_ecef_mps: FloatArray
    dt_sv_s: FloatArray
    ddt_sv_sps: FloatArray
    tgd_s: FloatArray
    var_eph_m2: FloatArray
    sv_ok: npt.NDArray[np.bool_]
    sv_reason: npt.NDArray[np.str_]

    @property
    def n_sats(self) -> int:
        """Number of satellite records N."""
        return int(self.sat.shape[0])

    @property
    def pr_corr_m(self) -> FloatArray:
        """(N,) pseudorange corrected for the satellite group delay [m]."""
        return np.asarray(self.pr_m - C_MPS * self.tgd_s)


def build_measurements(
    obs: ObsData,
    nav: NavData,
    systems: Sequence[str] = ("G", "C", "E"),
    signal_priority: dict[str, tuple[str, ...]] | None = None,
    max_prn: dict[str, int] | None = None,
) -> MeasurementTable:
    """Assemble the measurement table of a recording: select one signal per record, compute satellite states.

    Records of systems not in ``systems`` are dropped (they are not measurements of this run); every epoch of
    ``obs`` is kept, even when none of its records is usable. Satellites above ``max_prn`` of their system
    (default :data:`RTKLIB_MAX_PRN`) are kept but marked unusable with reason ``prn_out_of_range``.

    The table carries code, Doppler and C/N0 of the selected signal, not its carrier phase: no estimator uses
    phase yet. The phase stays in ``obs`` (every ``L`` code) and ``select_signal(...).cp_cyc`` for carrier
    smoothing and TDCP.
    """
    limits = dict(RTKLIB_MAX_PRN)
    if max_prn:
        limits.update(max_prn)
    systems = tuple(systems)
    sat_all = obs.sat
    sys_all = sat_all.astype("<U1")
    keep = np.isin(sys_all, systems)
    n_rec = int(keep.sum())
    code = np.full(n_rec, "", dtype="<U3")
    pr = np.full(n_rec, np.nan)
    dop = np.full(n_rec, np.nan)
    cn0 = np.full(n_rec, np.nan)
    sys_kept = sys_all[keep]
    for s in systems:
        sel_rows = sys_kept == s
        if not np.any(sel_rows):
            continue
        priority = None if signal_priority is None else signal_priority.get(s)
        sig = select_signal(obs, s, priority)
        rows_all = keep & (sys_all == s)
        code[sel_rows] = sig.code[rows_all]
        pr[sel_rows] = sig.pr_m[rows_all]
        dop[sel_rows] = sig.dop_hz[rows_all]
        cn0[sel_rows] = sig.cn0_dbhz[rows_all]
    sat = sat_all[keep]
    epoch_index = obs.epoch_index[keep].astype(np.int64)
    n_epochs = int(obs.week.shape[0])
    counts = np.bincount(epoch_index, minlength=n_epochs)
    epoch_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    glo_k = None
    if "R" in systems:
        glo_k = glonass_channels(sat, nav, obs.header.glonass_slots)
    freq = carrier_frequency_hz(sys_kept, code, glo_k)

    p_sv = np.full((n_rec, 3), np.nan)
    v_sv = np.full((n_rec, 3), np.nan)
    dts = np.full(n_rec, np.nan)
    ddts = np.full(n_rec, np.nan)
    tgd = np.zeros(n_rec)
    var_eph = np.full(n_rec, np.nan)
    ok = np.zeros(n_rec, dtype=bool)
    reason = np.full(n_rec, "", dtype="<U16")
    has_pr = np.isfinite(pr) & (pr > 0.0)
    reason[~has_pr] = "no_pseudorange"
    reason[has_pr & (freq <= 0.0)] = "unknown_signal"
    # per distinct satellite / system, not per record (iterating a numpy string array is slow)
    names, name_of = np.unique(sat, return_inverse=True)
    prn = np.array([int(x[1:]) if x[1:].isdigit() else 0 for x in names.tolist()], dtype=np.int64)
    prn = prn[name_of.reshape(-1)] if n_rec else np.zeros(0, dtype=np.int64)
    letters, letter_of = np.unique(sys_kept, return_inverse=True)
    limit = np.array([limits.get(x, 999) for x in letters.tolist()], dtype=np.int64)
    limit = limit[letter_of.reshape(-1)] if n_rec else np.zeros(0, int)
    over = prn > limit
    reason[has_pr & over] = "prn_out_of_range"
    candidates = has_pr & (freq > 0.0) & ~over
    rec_week = obs.week[epoch_index]
    t_rx = obs.tow_s[epoch_index]
    for wk in np.unique(rec_week[candidates]):
        rows = np.flatnonzero(candidates & (rec_week == wk))
        t_tx = t_rx[rows] - pr[rows] / C_MPS
        # Ephemerides are selected at the reception time, as RTKLIB does (the record cannot flip within the
        # ~0.07 s flight time at a selection boundary).
        t_sel = t_rx[rows]
        dt_poly = satellite_clock(nav, sat[rows], int(wk), t_tx, t_sel_tow_s=t_sel)
        t_tx = t_tx - np.nan_to_num(dt_poly, nan=0.0)
        st = satellite_states(nav, sat[rows], int(wk), t_tx, code=code[rows], t_sel_tow_s=t_sel)
        p_sv[rows] = st.p_sv_ecef_m
        v_sv[rows] = st.v_sv_ecef_mps
        dts[rows] = st.dt_sv_s
        ddts[rows] = st.ddt_sv_sps
        no_tgd = st.ok & ~np.isfinite(st.tgd_s)
        tgd[rows] = np.nan_to_num(st.tgd_s, nan=0.0)
        var_eph[rows] = st.var_eph_m2
        ok[rows] = st.ok & ~no_tgd
        reason[rows] = np.where(no_tgd, "no_group_delay", np.where(st.ok, "", st.reason))
    return MeasurementTable(
        week=obs.week.astype(np.int64),
        tow_s=obs.tow_s.astype(np.float64),
        flag=obs.flag.astype(np.int8),
        line=obs.line.astype(np.int64),
        epoch_start=epoch_start,
        epoch_index=epoch_index,
        sat=sat,
        system=sys_kept,
        code=code,
        freq_hz=freq,
        pr_m=pr,
        dop_hz=dop,
        cn0_dbhz=cn0,
        p_sv_ecef_m=p_sv,
        v_sv_ecef_mps=v_sv,
        dt_sv_s=dts,
        ddt_sv_sps=ddts,
        tgd_s=tgd,
        var_eph_m2=var_eph,
        sv_ok=ok,
        sv_reason=reason,
        unreadable=obs.unreadable,
    )
