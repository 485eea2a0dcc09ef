"""Weighted least-squares single-point positioning, batched over epochs.

The Gauss-Newton iteration runs for all epochs of a recording at once (each epoch its own little problem):
per record the measurement equation :func:`skyfactor.gnss.measurement.pseudorange_residual`, per epoch the
normal equations, solved in one batched call. The rules follow RTKLIB's ``pntpos`` so that the solutions match
it: state = position + one clock per constellation [m]; elevation mask re-applied at every iterate; no
atmosphere in the first iteration (the start may be far away); stop when ``|dx| < tol``; a solution needs at
least ``3 + K`` satellites (K constellations in use) and GDOP <= ``max_gdop``; the chi-square test of the
whitened residuals is reported and, optionally, rejects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..gnss.epoch import MeasurementTable
from ..gnss.frames import ecef_to_llh
from ..gnss.measurement import pseudorange_residual
from ..gnss.weighting import RtklibWeighting, WeightingModel
from ._records import AtmosphereSettings, evaluate_records
from .solution import EpochStatus, Solution

__all__ = [
    "CHI2_TABLE_999",
    "EpochOutputs",
    "WlsSettings",
    "batched_dops",
    "chi2_threshold",
    "dops_from_el_az",
    "duplicate_records",
    "previous_solution_start",
    "solve_wls",
    "usable_records",
    "validated_solution",
]

FloatArray = npt.NDArray[np.float64]

CHI2_TABLE_999 = np.array(
    [10.8, 13.8, 16.3, 18.5, 20.5, 22.5, 24.3, 26.1, 27.9, 29.6, 31.3, 32.9, 34.5, 36.1, 37.7, 39.3, 40.8, 42.3,
     43.8, 45.3, 46.8, 48.3, 49.7, 51.2, 52.6, 54.1, 55.5, 56.9, 58.3, 59.7, 61.1, 62.5, 63.9, 65.2, 66.6, 68.0,
     69.3, 70.7, 72.1, 73.4, 74.7, 76.0, 77.3, 78.6, 80.0, 81.3, 82.6, 84.0, 85.4, 86.7, 88.0, 89.3, 90.6, 91.9,
     93.3, 94.7, 96.0, 97.4, 98.7, 100.0, 101.0, 102.0, 103.0, 104.0, 105.0, 107.0, 108.0, 109.0, 110.0, 112.0,
     113.0, 114.0, 115.0, 116.0, 118.0, 119.0, 120.0, 122.0, 123.0, 125.0, 126.0, 127.0, 128.0, 129.0, 131.0,
     132.0, 133.0, 134.0, 135.0, 137.0, 138.0, 139.0, 140.0, 142.0, 143.0, 144.0, 145.0, 147.0, 148.0, 149.0]
)  # fmt: skip
"""Chi-square quantiles at 1 - alpha = 0.999 for 1..100 degrees of freedom (the table RTKLIB uses)."""


def chi2_threshold(dof: npt.ArrayLike) -> FloatArray:
    """Chi-square threshold (alpha = 0.001) for ``dof`` degrees of freedom; NaN for dof < 1.

    Beyond 100 degrees of freedom, the Wilson-Hilferty approximation.
    """
    d = np.asarray(dof, dtype=np.int64)
    out = np.full(d.shape, np.nan)
    small = (d >= 1) & (d <= 100)
    out[small] = CHI2_TABLE_999[d[small] - 1]
    big = d > 100
    if np.any(big):
        k = d[big].astype(np.float64)
        z = 3.090232306167813  # standard normal quantile at 0.999
        out[big] = k * (1.0 - 2.0 / (9.0 * k) + z * np.sqrt(2.0 / (9.0 * k))) ** 3
    return out


@dataclass(frozen=True)
class WlsSettings:
    """Settings of the WLS estimator (defaults reproduce RTKLIB's single-point mode)."""

    systems: tuple[str, ...] = ("G", "C", "E")
    """Constellations used, one clock state each, in this order."""
    elev_mask_rad: float = float(np.deg2rad(15.0))
    """Satellites below this elevation (at the current iterate) are not used."""
    cn0_mask_dbhz: float = 0.0
    """Satellites with a reported C/N0 below this are not used (0 disables)."""
    max_iter: int = 10
    """Gauss-Newton iterations at most; an epoch not converged by then is ``diverged``."""
    tol_m: float = 1e-4
    """Stop when ``|dx| < tol_m`` (norm over position and clocks, in metres)."""
    max_gdop: float = 30.0
    """Solutions with GDOP above this are rejected (``gdop``)."""
    chi2_reject: bool = False
    """Reject epochs failing the chi-square test (RTKLIB EX only warns)."""
    atmosphere: AtmosphereSettings = field(default_factory=AtmosphereSettings)
    """Ionosphere and troposphere models."""
    weighting: WeightingModel = field(default_factory=RtklibWeighting)
    """Measurement variance model."""
    atmosphere_first_iteration: bool = False
    """Apply iono/tropo already in the first iteration (RTKLIB does not)."""
    start: str = "previous"
    """Initial position of each epoch: ``previous`` (the last solved epoch before it, as RTKLIB's forward
    processing; the Earth's centre before the first) or ``origin`` (always the Earth's centre)."""


def dops_from_el_az(el_rad: FloatArray, az_rad: FloatArray) -> FloatArray:
    """GDOP, PDOP, HDOP, VDOP of one epoch's satellites (single-clock geometry); NaN with fewer than 4."""
    if el_rad.size < 4:
        return np.full(4, np.nan)
    ce = np.cos(el_rad)
    h = np.stack([ce * np.sin(az_rad), ce * np.cos(az_rad), np.sin(el_rad), np.ones_like(el_rad)], axis=1)
    try:
        q = np.linalg.inv(h.T @ h)
    except np.linalg.LinAlgError:
        return np.full(4, np.nan)
    d = np.diag(q)
    return np.sqrt(np.array([d.sum(), d[:3].sum(), d[:2].sum(), d[2]]))


def batched_dops(el: FloatArray, az: FloatArray, ep: npt.NDArray[np.int64], n_epochs: int) -> FloatArray:
    ce = np.cos(el)
    h = np.stack([ce * np.sin(az), ce * np.cos(az), np.sin(el), np.ones_like(el)], axis=1)
    hh = np.zeros((n_epochs, 4, 4))
    outer = h[:, :, None] * h[:, None, :]
    for i in range(4):
        for j in range(i, 4):
            col = np.bincount(ep, weights=outer[:, i, j], minlength=n_epochs)
            hh[:, i, j] = col
            hh[:, j, i] = col
    out = np.full((n_epochs, 4), np.nan)
    cnt = np.bincount(ep, minlength=n_epochs)
    good = cnt >= 4
    if np.any(good):
        det = np.linalg.det(hh[good])
        ok_idx = np.flatnonzero(good)[np.abs(det) > 1e-12]
        if ok_idx.size:
            q = np.linalg.inv(hh[ok_idx])
            d = np.diagonal(q, axis1=1, axis2=2)
            out[ok_idx] = np.sqrt(
                np.maximum(np.stack([d.sum(1), d[:, :3].sum(1), d[:, :2].sum(1), d[:, 2]], axis=1), 0.0)
            )
    return out


def solve_wls(
    table: MeasurementTable,
    iono_gps: FloatArray | None,
    settings: WlsSettings = WlsSettings(),
    *,
    iono_bds: FloatArray | None = None,
    x0_ecef_m: FloatArray | None = None,
    exclude: npt.NDArray[np.bool_] | None = None,
    pr_offset_m: FloatArray | None = None,
    var_extra_m2: FloatArray | None = None,
    estimator: str = "wls",
) -> Solution:
    """WLS solutions of every epoch of ``table`` (one batched Gauss-Newton over all epochs).

    ``x0_ecef_m`` (E, 3) optional start positions (default: ``settings.start``); ``exclude`` (M,) records to
    leave out (e.g. NLOS for ``wls-ne``); ``pr_offset_m`` (M,) subtracted from the pseudoranges (e.g. estimated
    NLOS delays for ``wls-nc``); ``var_extra_m2`` (M,) added to the variances.

    With ``start = "previous"`` the batch runs twice: from the Earth's centre, then from each epoch's last
    solved predecessor, which reproduces RTKLIB's sequential start without giving up the batching.
    """

    def batch(x0: FloatArray | None) -> Solution:
        return _solve_wls_batch(
            table, iono_gps, settings, iono_bds=iono_bds, x0_ecef_m=x0, exclude=exclude,
            pr_offset_m=pr_offset_m, var_extra_m2=var_extra_m2, estimator=estimator,
        )  # fmt: skip

    if x0_ecef_m is not None or settings.start == "origin":
        return batch(x0_ecef_m)
    return batch(previous_solution_start(batch(None)))


def previous_solution_start(sol: Solution) -> FloatArray:
    """(E, 3) start positions: for each epoch the last solved position strictly before it (0 before the first)."""
    ok = sol.ok
    idx = np.where(ok, np.arange(sol.n_epochs), -1)
    last = np.maximum.accumulate(idx)
    prev = np.concatenate([[-1], last[:-1]])
    x0 = np.zeros((sol.n_epochs, 3))
    has = prev >= 0
    x0[has] = sol.p_ecef_m[prev[has]]
    return x0


def _solve_wls_batch(
    table: MeasurementTable,
    iono_gps: FloatArray | None,
    settings: WlsSettings = WlsSettings(),
    *,
    iono_bds: FloatArray | None = None,
    x0_ecef_m: FloatArray | None = None,
    exclude: npt.NDArray[np.bool_] | None = None,
    pr_offset_m: FloatArray | None = None,
    var_extra_m2: FloatArray | None = None,
    estimator: str = "wls",
) -> Solution:
    """One batched Gauss-Newton over all epochs from ``x0_ecef_m`` (default: the Earth's centre)."""
    systems = tuple(settings.systems)
    k_sys = len(systems)
    nx = 3 + k_sys
    n_ep = table.n_epochs
    m = table.sat.shape[0]
    ep = table.epoch_index
    sys_col, base_ok = usable_records(table, settings, exclude)
    pr = table.pr_corr_m.copy()
    if pr_offset_m is not None:
        pr = pr - np.nan_to_num(pr_offset_m, nan=0.0)
    p_sv = np.nan_to_num(table.p_sv_ecef_m, nan=0.0)
    dts = np.nan_to_num(table.dt_sv_s, nan=0.0)
    var_eph = np.nan_to_num(table.var_eph_m2, nan=0.0)
    tow_rec = table.tow_s[ep]

    x = np.zeros((n_ep, nx))
    if x0_ecef_m is not None:
        x[:, :3] = np.nan_to_num(x0_ecef_m, nan=0.0)
    n_base = np.bincount(ep[base_ok], minlength=n_ep)
    no_meas = n_base == 0
    out = EpochOutputs.empty(n_ep, m, nx, k_sys, n_base)
    status, reason, n_iter, cov, x_out, chi2 = out.status, out.reason, out.n_iter, out.cov, out.x, out.chi2
    n_used_out, sys_present_out, used_out, res_out = out.n_used, out.present, out.used, out.res
    el_out, az_out, var_out = out.el, out.az, out.var
    active = ~no_meas

    for it in range(settings.max_iter):
        if not np.any(active):
            break
        rec = np.flatnonzero(active[ep] & base_ok)
        e_rec = ep[rec]
        p_rx = x[e_rec, :3]
        with_atm = it > 0 or settings.atmosphere_first_iteration
        llh_ep = np.zeros((n_ep, 3))
        act_rows = np.flatnonzero(active)
        llh_ep[act_rows] = ecef_to_llh(x[act_rows, :3])
        ev = evaluate_records(
            p_rx,
            p_sv[rec],
            tow_rec[rec],
            table.system[rec],
            table.freq_hz[rec],
            table.cn0_dbhz[rec],
            var_eph[rec],
            iono_gps=iono_gps,
            iono_bds=iono_bds,
            atmosphere=settings.atmosphere,
            weighting=settings.weighting,
            with_atmosphere=with_atm,
            llh_rx=llh_ep[e_rec],
        )
        use = ev.el_rad >= settings.elev_mask_rad
        rec, e_rec, p_rx = rec[use], e_rec[use], p_rx[use]
        el, az = ev.el_rad[use], ev.az_rad[use]
        var = ev.var_m2[use]
        if var_extra_m2 is not None:
            var = var + np.nan_to_num(var_extra_m2[rec], nan=0.0)
        b_rx = x[e_rec, 3 + sys_col[rec]]
        r, j_pos = pseudorange_residual(pr[rec], p_rx, b_rx, p_sv[rec], dts[rec], ev.delay_m[use])
        w = 1.0 / var

        act_idx = np.flatnonzero(active)
        n_used = np.bincount(e_rec, minlength=n_ep)
        present = np.zeros((n_ep, k_sys), dtype=bool)
        present[e_rec, sys_col[rec]] = True
        k_present = present.sum(axis=1)
        lack = active & (n_used < 3 + k_present)
        if np.any(lack):
            status[lack] = EpochStatus.TOO_FEW_SATS.value
            for i in np.flatnonzero(lack):
                reason[i] = f"{n_used[i]} satellites for {3 + k_present[i]} unknowns"
            active &= ~lack
        # Jacobian of the residual over the full state: [J_pos, -1 in the clock column of the system].
        jac = np.zeros((rec.size, nx))
        jac[:, :3] = j_pos
        jac[np.arange(rec.size), 3 + sys_col[rec]] = -1.0
        keep = active[e_rec]
        rec, e_rec, jac, r, w = rec[keep], e_rec[keep], jac[keep], r[keep], w[keep]
        el, az, var = el[keep], az[keep], var[keep]
        act_idx = np.flatnonzero(active)
        if act_idx.size == 0:
            break
        nmat = np.zeros((n_ep, nx, nx))
        rhs = np.zeros((n_ep, nx))
        wj = jac * w[:, None]
        for a in range(nx):
            rhs[:, a] = np.bincount(e_rec, weights=wj[:, a] * r, minlength=n_ep)
            for b in range(a, nx):
                col = np.bincount(e_rec, weights=wj[:, a] * jac[:, b], minlength=n_ep)
                nmat[:, a, b] = col
                nmat[:, b, a] = col
        # Clocks of constellations absent from an epoch: a unit-information pseudo-observation keeps the
        # system regular without touching the other states (RTKLIB's rank-deficiency constraint).
        absent = ~present
        for j in range(k_sys):
            nmat[absent[:, j], 3 + j, 3 + j] = 1.0 / 0.01
        sub = nmat[act_idx]
        try:
            qinv = np.linalg.inv(sub)
            bad = ~np.all(np.isfinite(qinv), axis=(1, 2))
        except np.linalg.LinAlgError:
            qinv = np.full_like(sub, np.nan)
            bad = np.ones(act_idx.size, dtype=bool)
            for t in range(act_idx.size):
                try:
                    qinv[t] = np.linalg.inv(sub[t])
                    bad[t] = False
                except np.linalg.LinAlgError:
                    pass
        if np.any(bad):
            status[act_idx[bad]] = EpochStatus.SINGULAR.value
            reason[act_idx[bad]] = "singular normal equations"
            active[act_idx[bad]] = False
        good = ~bad
        act_idx, qinv = act_idx[good], qinv[good]
        dx = -np.einsum("eab,eb->ea", qinv, rhs[act_idx])
        x[act_idx] += dx
        n_iter[act_idx] = it + 1
        conv = np.linalg.norm(dx, axis=1) < settings.tol_m
        done = act_idx[conv]
        if done.size:
            x_out[done] = x[done]
            cov[done] = qinv[conv][:, :3, :3]
            n_used_out[done] = n_used[done]
            sys_present_out[done] = present[done]
            in_done = np.zeros(n_ep, dtype=bool)
            in_done[done] = True
            sel = in_done[e_rec]
            rr = rec[sel]
            used_out[rr] = True
            res_out[rr] = r[sel]
            el_out[rr] = el[sel]
            az_out[rr] = az[sel]
            var_out[rr] = var[sel]
            chi2[done] = np.bincount(e_rec[sel], weights=r[sel] ** 2 * w[sel], minlength=n_ep)[done]
            status[done] = EpochStatus.OK.value
            active[done] = False
    if np.any(active):
        for i in np.flatnonzero(active):
            reason[i] = f"not converged in {settings.max_iter} iterations"

    return validated_solution(estimator, table, settings, out)


@dataclass(frozen=True)
class EpochOutputs:
    """What a per-epoch estimator fills in place (E epochs, M records, N states) for :func:`validated_solution`."""

    status: npt.NDArray[np.str_]
    """(E,) :class:`EpochStatus` values (``diverged`` until solved, ``no_measurements`` from the start)."""
    reason: npt.NDArray[np.str_]
    """(E,) why an epoch is not ``ok``."""
    n_iter: npt.NDArray[np.int64]
    """(E,) iterations."""
    cov: FloatArray
    """(E, 3, 3) position covariance [m^2]."""
    x: FloatArray
    """(E, N) position and clocks [m]."""
    n_used: npt.NDArray[np.int64]
    """(E,) records used."""
    present: npt.NDArray[np.bool_]
    """(E, K) constellations with records in the epoch."""
    chi2: FloatArray
    """(E,) weighted sum of squared residuals."""
    used: npt.NDArray[np.bool_]
    """(M,) record used."""
    res: FloatArray
    """(M,) post-fit residual [m]."""
    el: FloatArray
    """(M,) elevation [rad]."""
    az: FloatArray
    """(M,) azimuth [rad]."""
    var: FloatArray
    """(M,) variance [m^2]."""

    @classmethod
    def empty(
        cls, n_epochs: int, n_records: int, n_states: int, n_systems: int, n_base: npt.ArrayLike
    ) -> EpochOutputs:
        """Blank outputs; epochs with no usable record (``n_base`` (E,) == 0) are ``no_measurements``."""
        e, m = n_epochs, n_records
        out = cls(
            status=np.full(e, EpochStatus.DIVERGED.value, dtype="<U16"),
            reason=np.full(e, "", dtype="<U64"),
            n_iter=np.zeros(e, dtype=np.int64),
            cov=np.full((e, 3, 3), np.nan),
            x=np.full((e, n_states), np.nan),
            n_used=np.zeros(e, dtype=np.int64),
            present=np.zeros((e, n_systems), dtype=bool),
            chi2=np.full(e, np.nan),
            used=np.zeros(m, dtype=bool),
            res=np.full(m, np.nan),
            el=np.full(m, np.nan),
            az=np.full(m, np.nan),
            var=np.full(m, np.nan),
        )
        no_meas = np.asarray(n_base) == 0
        out.status[no_meas] = EpochStatus.NO_MEASUREMENTS.value
        out.reason[no_meas] = "no usable measurement"
        return out


def validated_solution(
    estimator: str, table: MeasurementTable, ws: WlsSettings, out: EpochOutputs
) -> Solution:
    """Validate per-epoch estimates and assemble the :class:`Solution` (shared by WLS and the per-epoch graph).

    GDOP over the records used (RTKLIB's single-clock geometry) must be in (0, ``max_gdop``]; with
    ``chi2_reject`` the chi-square test of the whitened residuals must pass. ``status`` and ``reason`` are
    updated in place; position, clocks and covariance are blanked for epochs that are not ``ok``.
    """
    status, reason, chi2 = out.status, out.reason, out.chi2
    used, el, az, n_used, present = out.used, out.el, out.az, out.n_used, out.present
    n_ep = table.n_epochs
    ep = table.epoch_index
    ok = status == EpochStatus.OK.value
    dops = np.full((n_ep, 4), np.nan)
    if np.any(used):
        dops = batched_dops(el[used], az[used], ep[used], n_ep)
    dof = n_used - 3 - present.sum(axis=1)
    thr = chi2_threshold(dof)
    gdop_bad = ok & ~(dops[:, 0] > 0.0) | ok & (dops[:, 0] > ws.max_gdop)
    status[gdop_bad] = EpochStatus.GDOP.value
    for i in np.flatnonzero(gdop_bad):
        reason[i] = f"GDOP {dops[i, 0]:.1f} > {ws.max_gdop:g}"
    if ws.chi2_reject:
        chi_bad = (status == EpochStatus.OK.value) & (dof > 0) & (chi2 > thr)
        status[chi_bad] = EpochStatus.CHI2.value
        for i in np.flatnonzero(chi_bad):
            reason[i] = f"chi-square {chi2[i]:.1f} > {thr[i]:.1f} ({dof[i]} dof)"
    ok = status == EpochStatus.OK.value
    return Solution(
        estimator=estimator,
        systems=tuple(ws.systems),
        week=table.week.copy(),
        tow_s=table.tow_s.copy(),
        status=status,
        reason=reason,
        p_ecef_m=np.where(ok[:, None], out.x[:, :3], np.nan),
        clock_m=np.where(ok[:, None] & present, out.x[:, 3:], np.nan),
        cov_ecef_m2=np.where(ok[:, None, None], out.cov, np.nan),
        n_sats=np.where(ok, n_used, 0),
        dops=dops,
        chi2=chi2,
        chi2_threshold=thr,
        n_iter=out.n_iter,
        residual_m=out.res,
        used=used & ok[ep],
        el_rad=el,
        az_rad=az,
        var_m2=out.var,
    )


def usable_records(
    table: MeasurementTable, settings: WlsSettings, exclude: npt.NDArray[np.bool_] | None = None
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """Which records an estimator may use, before the elevation mask (which depends on the position).

    Returns ``(sys_col, usable)``: (M,) the clock column of each record's constellation in ``settings.systems``
    (-1 when the system is not used) and (M,) records with a healthy ephemeris, a pseudorange, C/N0 at or
    above the mask, not in ``exclude`` and not duplicated within their epoch.
    """
    sys_col = np.full(table.sat.shape[0], -1, dtype=np.int64)
    for j, s in enumerate(settings.systems):
        sys_col[table.system == s] = j
    usable = table.sv_ok & (sys_col >= 0) & np.isfinite(table.pr_m)
    if settings.cn0_mask_dbhz > 0.0:
        usable &= ~(np.isfinite(table.cn0_dbhz) & (table.cn0_dbhz < settings.cn0_mask_dbhz))
    if exclude is not None:
        usable &= ~exclude
    usable &= ~duplicate_records(table.epoch_index, table.sat)
    return sys_col, usable


def duplicate_records(ep: npt.NDArray[np.int64], sat: npt.NDArray[np.str_]) -> npt.NDArray[np.bool_]:
    """Records whose satellite appears more than once in its epoch (both copies are dropped, as RTKLIB does)."""
    if sat.size == 0:
        return np.zeros(0, dtype=bool)
    key = np.char.add(ep.astype("<U8"), sat)
    _, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    return np.asarray(counts[inv] > 1)
