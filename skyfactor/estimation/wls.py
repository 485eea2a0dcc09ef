"""Weighted least-squares single-point positioning, batched over epochs.

The Gauss-Newton iteration runs for all epochs of a recording at once (each epoch its own little problem):
per record the measurement equation :func:`skyfactor.gnss.measurement.pseudorange_residual`, per epoch the
normal equations, solved in one batched call. The rules follow RTKLIB's ``pntpos`` so that the solutions match
it: state = position + one clock per constellation [m]; elevation mask re-applied at every iterate; no
atmosphere in the first iteration (the start may be far away); stop when ``|dx| < tol``; a solution needs at
least ``3 + K`` satellites (K constellations in use) and GDOP <= ``max_gdop``; the chi-square test of the
whitened residuals is reported and, optionally, rejects.

Beyond RTKLIB (:mod:`skyfactor.estimation.integrity`, none of which fires on the shared real recordings): an
epoch is ``singular`` by one explicit rule (:func:`~skyfactor.estimation.integrity.well_conditioned`), not by
whether LAPACK raises; records whose pseudorange no geometry allows are left out before iterating; an epoch
with a gross error (a record disagreeing with the others' fix by far more than the recording's own
residuals, see :func:`~skyfactor.estimation.integrity.gross_limit_m`) is re-solved without the offending
records, or is ``suspect``; with ``separation_check`` (opt-in) an epoch failing the chi-square test whose fix
moves by more than ``separation_limit_m`` without its most suspicious record is ``suspect``; a fix
inconsistent with its neighbours is ``suspect``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..gnss.epoch import MeasurementTable
from ..gnss.frames import ecef_to_llh
from ..gnss.measurement import pseudorange_residual
from ..gnss.weighting import RtklibWeighting, WeightingModel
from .inputs import (
    EstimatorRecords,
    duplicate_records,
    estimator_records,
    previous_solution_start,
    screened_records,
)
from .integrity import (
    RCOND_MIN,
    IntegritySettings,
    deleted_residuals,
    gross_errors,
    gross_limit_m,
    history_outliers,
    ill_conditioned,
    normal_matrices_clocks,
    place_outliers,
    separation_outliers,
    well_conditioned,
)
from .records import AtmosphereSettings, evaluate_records, replicate_epochs
from .solution import EpochStatus, Estimator, Solution

__all__ = [
    "CHI2_TABLE_999",
    "DIVERGED_HEIGHT_M",
    "EpochOutputs",
    "WlsSettings",
    "WlsStart",
    "batched_dops",
    "chi2_threshold",
    "dops_from_el_az",
    "duplicate_records",
    "history_checked",
    "previous_solution_start",
    "screened_records",
    "solve_wls",
    "usable_records",
    "validated_solution",
    "with_status",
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

DIVERGED_HEIGHT_M = 1.0e6
"""An iterate more than this far from the ellipsoid [m] has diverged: when its satellites fall below the
elevation mask there, the epoch is ``diverged`` (the cause), not ``too_few_sats``."""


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


class WlsStart(StrEnum):
    """Initial position of each epoch's Gauss-Newton iteration (:attr:`WlsSettings.start`)."""

    PREVIOUS = "previous"
    """The last solved epoch before it, as RTKLIB's forward processing; the Earth's centre before the first."""
    ORIGIN = "origin"
    """Always the Earth's centre."""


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
    start: WlsStart = WlsStart.PREVIOUS
    """Initial position of each epoch (a :class:`WlsStart`; its string values are converted)."""
    integrity: IntegritySettings = field(default_factory=IntegritySettings)
    """Pseudorange pre-check, gross-error exclusion and history test (:mod:`~skyfactor.estimation.integrity`)."""

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "start", WlsStart(self.start))
        except ValueError:
            choices = ", ".join(m.value for m in WlsStart)
            raise ConfigError(f"WlsSettings.start must be one of {choices}, got {self.start!r}") from None


def dops_from_el_az(el_rad: FloatArray, az_rad: FloatArray) -> FloatArray:
    """GDOP, PDOP, HDOP, VDOP of one epoch's satellites (single-clock geometry); NaN with fewer than 4 or a
    geometry that fails :func:`~skyfactor.estimation.integrity.well_conditioned`."""
    if el_rad.size < 4:
        return np.full(4, np.nan)
    ce = np.cos(el_rad)
    h = np.stack([ce * np.sin(az_rad), ce * np.cos(az_rad), np.sin(el_rad), np.ones_like(el_rad)], axis=1)
    hh = h.T @ h
    if not well_conditioned(hh):
        return np.full(4, np.nan)
    q = np.linalg.inv(hh)
    d = np.diag(q)
    return np.sqrt(np.array([d.sum(), d[:3].sum(), d[:2].sum(), d[2]]))


def batched_dops(el: FloatArray, az: FloatArray, ep: npt.NDArray[np.int64], n_epochs: int) -> FloatArray:
    """(E, 4) GDOP, PDOP, HDOP, VDOP of the records ``el``, ``az`` [rad] of epochs ``ep`` (as
    :func:`dops_from_el_az`, batched); NaN rows for epochs with fewer than 4 or an ill-conditioned geometry."""
    ce = np.cos(el)
    h = np.stack([ce * np.sin(az), ce * np.cos(az), np.sin(el), np.ones_like(el)], axis=1)
    hh, _ = normal_matrices_clocks(
        h[:, :3], np.zeros(el.size, dtype=np.int64), 1, np.ones(el.size), ep, n_epochs, clock_sign=1.0
    )
    out = np.full((n_epochs, 4), np.nan)
    cnt = np.bincount(ep, minlength=n_epochs)
    good = cnt >= 4
    if np.any(good):
        ok_idx = np.flatnonzero(good)[well_conditioned(hh[good])]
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
    estimator: Estimator = Estimator.WLS,
) -> Solution:
    """WLS solutions of every epoch of ``table`` (one batched Gauss-Newton over all epochs).

    ``x0_ecef_m`` (E, 3) optional start positions (default: ``settings.start``); ``exclude`` (M,) records to
    leave out (e.g. NLOS for ``wls-ne``); ``pr_offset_m`` (M,) subtracted from the pseudoranges (e.g. estimated
    NLOS delays for ``wls-nc``); ``var_extra_m2`` (M,) added to the variances.

    With ``start = WlsStart.PREVIOUS`` the batch runs twice: from the Earth's centre, then from each epoch's last
    solved predecessor, which reproduces RTKLIB's sequential start without giving up the batching.

    Then (``settings.integrity``): an epoch with a gross error (or one that diverged or lost its satellites
    while enough usable records remain) is solved again with each of its records left out (all candidates
    of all such epochs in one batch), and takes the candidate with the smallest chi-square that passes every
    test with at least one degree of freedom left, up to ``max_exclusions`` records; the records left out
    carry a reason in ``Solution.record_reason``. Epochs no candidate clears keep their status, ``suspect``
    for a gross error. Then (opt-in) epochs failing the chi-square test that hang on one record become
    ``suspect`` (:func:`separation_checked`), and last, fixes inconsistent with their neighbours
    (:func:`history_checked`).
    """

    def batch(
        x0: FloatArray | None, tab: MeasurementTable = table, ex: npt.NDArray[np.bool_] | None = exclude,
        rows: npt.NDArray[np.int64] | None = None,
    ) -> Solution:  # fmt: skip
        return _solve_wls_batch(
            tab, iono_gps, settings, iono_bds=iono_bds, x0_ecef_m=x0, exclude=ex,
            pr_offset_m=pr_offset_m if pr_offset_m is None or rows is None else pr_offset_m[rows],
            var_extra_m2=var_extra_m2 if var_extra_m2 is None or rows is None else var_extra_m2[rows],
            estimator=estimator, inputs=inputs if tab is table and ex is exclude and rows is None else None,
        )  # fmt: skip

    # The screened inputs of the whole table, computed once for the one or two passes over it.
    inputs = estimator_records(table, settings, exclude, pr_offset_m)
    if x0_ecef_m is not None or settings.start is WlsStart.ORIGIN:
        x0 = x0_ecef_m
    else:
        x0 = previous_solution_start(batch(None))
    sol = batch(x0)
    if settings.integrity.gross_check:
        x0_all = np.zeros((table.n_epochs, 3)) if x0 is None else np.nan_to_num(x0, nan=0.0)
        sol = _gross_checked(sol, table, settings, x0_all, exclude, batch, inputs.usable)
    if settings.integrity.separation_check:
        sol = separation_checked(sol, table, settings)
    return history_checked(sol, table.epoch_index, settings.integrity)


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
    estimator: Estimator = Estimator.WLS,
    inputs: EstimatorRecords | None = None,
) -> Solution:
    """One batched Gauss-Newton over all epochs from ``x0_ecef_m`` (default: the Earth's centre).

    ``inputs``: the :func:`estimator_records` of ``table``, ``settings``, ``exclude`` and ``pr_offset_m``
    when the caller has them already (computed here otherwise)."""
    systems = tuple(settings.systems)
    k_sys = len(systems)
    nx = 3 + k_sys
    n_ep = table.n_epochs
    m = table.sat.shape[0]
    ep = table.epoch_index
    if inputs is None:
        inputs = estimator_records(table, settings, exclude, pr_offset_m)
    sys_col, base_ok, record_reason = inputs.sys_col, inputs.usable, inputs.screen_reason
    pr, p_sv, dts, var_eph = inputs.pr_m, inputs.p_sv_ecef_m, inputs.dt_sv_s, inputs.var_eph_m2
    tow_rec = table.tow_s[ep]

    x = np.zeros((n_ep, nx))
    if x0_ecef_m is not None:
        x[:, :3] = np.nan_to_num(x0_ecef_m, nan=0.0)
    n_base = np.bincount(ep[base_ok], minlength=n_ep)
    no_meas = n_base == 0
    out = EpochOutputs.empty(n_ep, m, nx, k_sys, n_base)
    out.record_reason[:] = record_reason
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
        r, j_pos = pseudorange_residual(pr[rec], p_rx, b_rx, p_sv[rec], dts[rec], ev.atmos_delay_m[use])
        w = 1.0 / var

        act_idx = np.flatnonzero(active)
        n_used = np.bincount(e_rec, minlength=n_ep)
        present = np.zeros((n_ep, k_sys), dtype=bool)
        present[e_rec, sys_col[rec]] = True
        k_present = present.sum(axis=1)
        lack = active & (n_used < 3 + k_present)
        if np.any(lack):
            li = np.flatnonzero(lack)
            lack_status(status, reason, li, n_used[li], k_present[li], llh_ep[li, 2], it)
            active &= ~lack
        # Jacobian of the residual over the full state: [J_pos, -1 in the clock column of the system].
        # (built from the position Jacobian and the record's system, the zero products left out)
        keep = active[e_rec]
        rec, e_rec, j_pos, r, w = rec[keep], e_rec[keep], j_pos[keep], r[keep], w[keep]
        el, az, var = el[keep], az[keep], var[keep]
        act_idx = np.flatnonzero(active)
        if act_idx.size == 0:
            break
        nmat, rhs = normal_matrices_clocks(j_pos, sys_col[rec], k_sys, w, e_rec, n_ep, r)
        # Clocks of constellations absent from an epoch: a unit-information pseudo-observation keeps the
        # system regular without touching the other states (RTKLIB's rank-deficiency constraint).
        absent = ~present
        for j in range(k_sys):
            nmat[absent[:, j], 3 + j, 3 + j] = 1.0 / 0.01
        sub = nmat[act_idx]
        # One explicit rule decides what is solvable (the same in the graph), not whether LAPACK raises.
        bad, rcond = ill_conditioned(sub)
        qinv = np.full_like(sub, np.nan)
        if np.any(~bad):
            qinv[~bad] = np.linalg.inv(sub[~bad])
        if np.any(bad):
            status[act_idx[bad]] = EpochStatus.SINGULAR.value
            reason[act_idx[bad]] = [singular_reason(v) for v in rcond[bad].tolist()]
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
    record_reason: npt.NDArray[np.str_]
    """(M,) why a usable record was left out ('' for the others)."""

    @classmethod
    def empty(
        cls, n_epochs: int, n_records: int, n_states: int, n_systems: int, n_base: npt.ArrayLike
    ) -> EpochOutputs:
        """Blank outputs; epochs with no usable record (``n_base`` (E,) == 0) are ``no_measurements``."""
        e, m = n_epochs, n_records
        out = cls(
            status=np.full(e, EpochStatus.DIVERGED.value, dtype="<U16"),
            reason=np.zeros(e, dtype="<U64"),  # all '' (zero-filled: cheaper than np.full)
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
            record_reason=np.zeros(m, dtype="<U96"),
        )
        no_meas = np.asarray(n_base) == 0
        out.status[no_meas] = EpochStatus.NO_MEASUREMENTS.value
        out.reason[no_meas] = "no usable measurement"
        return out


def validated_solution(
    estimator: Estimator, table: MeasurementTable, ws: WlsSettings, out: EpochOutputs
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
        record_reason=out.record_reason,
    )


def usable_records(
    table: MeasurementTable, settings: WlsSettings, exclude: npt.NDArray[np.bool_] | None = None
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """Which records an estimator may use, before the elevation mask (which depends on the position).

    Returns ``(sys_col, usable)``: (M,) the clock column of each record's constellation in ``settings.systems``
    (-1 when the system is not used) and (M,) records with a healthy ephemeris, a pseudorange, C/N0 at or
    above the mask, not in ``exclude``, not duplicated within their epoch and (with
    ``settings.integrity.pr_check``) passing the pseudorange pre-check (see :func:`screened_records`).
    """
    sys_col, usable, _ = screened_records(table, settings, exclude)
    return sys_col, usable


def singular_reason(rcond: float) -> str:
    """The reason of an epoch whose normal matrix fails the conditioning rule (shared by WLS and the graph)."""
    return f"singular normal equations (rcond {rcond:.1e} < {RCOND_MIN:g})"


def lack_status(
    status: npt.NDArray[np.str_],
    reason: npt.NDArray[np.str_],
    epochs: npt.NDArray[np.int64],
    n_used: npt.NDArray[np.int64],
    k_present: npt.NDArray[np.int64],
    h_m: FloatArray,
    iteration: int,
) -> None:
    """Mark ``epochs`` (indices into ``status`` and ``reason``) that have fewer satellites than unknowns.

    ``n_used``, ``k_present`` (satellites and constellations above the mask) and ``h_m`` (the iterate's
    height) are aligned with ``epochs``. After the first iteration, an iterate more than
    :data:`DIVERGED_HEIGHT_M` from the ellipsoid has diverged and taken the satellites below the mask:
    ``diverged``, with that cause, instead of a satellite count that hides it (shared by WLS and the graph).
    """
    for k, i in enumerate(np.asarray(epochs).tolist()):
        need = int(3 + k_present[k])
        if iteration > 0 and not abs(float(h_m[k])) <= DIVERGED_HEIGHT_M:
            status[i] = EpochStatus.DIVERGED.value
            reason[i] = f"diverged to {float(h_m[k]):.2g} m height; {n_used[k]} sats above mask for {need}"
        else:
            status[i] = EpochStatus.TOO_FEW_SATS.value
            reason[i] = f"{n_used[k]} satellites for {need} unknowns"


def gross_reason(sat: str, deleted_m: float, limit_m: float) -> str:
    """The reason of an epoch left with a gross error."""
    return f"gross error: {sat} {deleted_m:.3g} m off the others' fix (limit {limit_m:.3g} m)"


def _deleted(table: MeasurementTable, ws: WlsSettings, sol: Solution) -> tuple[FloatArray, FloatArray]:
    """Deleted residuals and redundancies of the records ``sol`` used (also in epochs it did not accept)."""
    sys_col = np.full(table.sat.shape[0], 0, dtype=np.int64)
    for j, sname in enumerate(ws.systems):
        sys_col[table.system == sname] = j
    used = np.isfinite(sol.residual_m)
    return deleted_residuals(
        sol.residual_m, sol.var_m2, sol.el_rad, sol.az_rad, sys_col, table.epoch_index, used, table.n_epochs,
        len(ws.systems),
    )  # fmt: skip


def with_status(
    sol: Solution, ep: npt.NDArray[np.int64], bad: npt.NDArray[np.bool_], code: str, why: npt.NDArray[np.str_]
) -> Solution:
    """``sol`` with the epochs ``bad`` (E,) set to status ``code`` and reason ``why`` (E,), fields blanked."""
    if not np.any(bad):
        return sol
    status = sol.status.copy()
    reason = sol.reason.astype(np.result_type(sol.reason.dtype, why.dtype))  # room for the longer reasons
    status[bad] = code
    reason[bad] = why[bad]
    keep = ~bad
    return replace(
        sol,
        status=status,
        reason=reason,
        p_ecef_m=np.where(keep[:, None], sol.p_ecef_m, np.nan),
        clock_m=np.where(keep[:, None], sol.clock_m, np.nan),
        cov_ecef_m2=np.where(keep[:, None, None], sol.cov_ecef_m2, np.nan),
        n_sats=np.where(keep, sol.n_sats, 0),
        used=sol.used & keep[ep],
    )


def separation_checked(sol: Solution, table: MeasurementTable, ws: WlsSettings) -> Solution:
    """``sol`` with the epochs that fail the chi-square test and hang on one record ``suspect`` (see
    :func:`~skyfactor.estimation.integrity.separation_outliers`)."""
    sys_col = np.full(table.sat.shape[0], 0, dtype=np.int64)
    for j, sname in enumerate(ws.systems):
        sys_col[table.system == sname] = j
    failing = sol.ok & (sol.chi2 > sol.chi2_threshold)
    bad, why = separation_outliers(
        sol.residual_m, sol.var_m2, sol.el_rad, sol.az_rad, sys_col, table.epoch_index,
        np.isfinite(sol.residual_m), len(ws.systems), failing, table.sat, ws.integrity,
    )  # fmt: skip
    return with_status(sol, table.epoch_index, bad, EpochStatus.SUSPECT.value, why)


def history_checked(sol: Solution, ep: npt.NDArray[np.int64], settings: IntegritySettings) -> Solution:
    """``sol`` with the fixes where no receiver can be, then those inconsistent with their neighbours,
    ``suspect`` (``ep`` (M,): the epoch of each record; see
    :func:`~skyfactor.estimation.integrity.place_outliers` and
    :func:`~skyfactor.estimation.integrity.history_outliers`)."""
    bad, why = place_outliers(sol.p_ecef_m, sol.ok, settings)
    sol = with_status(sol, ep, bad, EpochStatus.SUSPECT.value, why)
    if not settings.history_check:
        return sol
    t = sol.week.astype(np.float64) * 604800.0 + sol.tow_s
    bad, why = history_outliers(t, sol.p_ecef_m, sol.dops[:, 1], sol.ok, settings)
    return with_status(sol, ep, bad, EpochStatus.SUSPECT.value, why)


def _gross_checked(
    sol: Solution,
    table: MeasurementTable,
    settings: WlsSettings,
    x0: FloatArray,
    exclude: npt.NDArray[np.bool_] | None,
    batch: Callable[..., Solution],
    usable: npt.NDArray[np.bool_] | None = None,
) -> Solution:
    """The gross-error test of :func:`solve_wls`: recover what leaving records out recovers, flag the rest.

    ``x0`` (E, 3) the start of each epoch; ``batch(x0, tab, ex, rows)`` solves table ``tab`` (whose records
    are ``rows`` of ``table``) with exclusions ``ex``; ``usable`` (M,) the ``screened_records`` of ``table``
    with ``exclude`` when the caller has them (computed here otherwise).
    """
    integ = settings.integrity
    ep = table.epoch_index
    m = table.sat.shape[0]
    n_ep = table.n_epochs
    dres, red = _deleted(table, settings, sol)
    ok_rec = sol.ok[ep]
    limit = gross_limit_m(np.where(ok_rec, dres, np.nan), red, integ)
    gross, worst = gross_errors(dres, red, ep, n_ep, limit, integ)
    gross &= sol.ok
    working = gross.copy()
    cand_used = np.isfinite(sol.residual_m)
    if integ.max_exclusions > 0:
        # A blunder can also make the iteration diverge (or wander off until its satellites set): such epochs
        # try the same exclusions, among all their usable records, when enough remain to check the result.
        if usable is None:
            _, usable, _ = screened_records(table, settings, exclude)
        n_usable = np.bincount(ep[usable], minlength=n_ep)
        k_sys = np.zeros(n_ep, dtype=np.int64)
        for sname in settings.systems:
            k_sys += np.bincount(ep[usable & (table.system == sname)], minlength=n_ep) > 0
        lost = np.isin(sol.status, [EpochStatus.DIVERGED.value, EpochStatus.TOO_FEW_SATS.value])
        lost &= n_usable >= 3 + k_sys + 2
        working |= lost
        cand_used = cand_used | (lost[ep] & usable)
    base = np.zeros(m, dtype=bool) if exclude is None else np.asarray(exclude, dtype=bool)
    extra = np.zeros(m, dtype=bool)
    why = np.full(m, "", dtype="<U96")
    resolved = np.zeros(n_ep, dtype=bool)
    cand_dres = dres
    for _level in range(integ.max_exclusions):
        epochs = np.flatnonzero(working)
        if epochs.size == 0:
            break
        c_ep_l: list[int] = []
        c_rec_l: list[int] = []
        for e in epochs.tolist():
            s0, s1 = int(table.epoch_start[e]), int(table.epoch_start[e + 1])
            for r in (s0 + np.flatnonzero(cand_used[s0:s1])).tolist():
                c_ep_l.append(e)
                c_rec_l.append(r)
        c_ep = np.asarray(c_ep_l, dtype=np.int64)
        c_rec = np.asarray(c_rec_l, dtype=np.int64)
        if c_ep.size == 0:
            break
        sub, src = replicate_epochs(table, c_ep)
        sub_ex = (base | extra)[src]
        sub_ex[sub.epoch_start[:-1] + (c_rec - table.epoch_start[c_ep])] = True
        cs = batch(x0[c_ep], sub, sub_ex, src)
        c_dres, c_red = _deleted(sub, settings, cs)
        c_gross, _ = gross_errors(c_dres, c_red, sub.epoch_index, sub.n_epochs, limit, integ)
        dof = cs.n_sats - 3 - np.sum(np.isfinite(cs.clock_m), axis=1)
        passes = cs.ok & (dof >= 1) & ~c_gross
        tried = cs.ok & c_gross
        next_used = np.zeros(m, dtype=bool)
        next_dres = np.full(m, np.nan)
        for e in epochs.tolist():
            cands = np.flatnonzero(c_ep == e)
            pick = cands[passes[cands]]
            if pick.size:
                resolved[e] = True
                working[e] = False
            else:
                pick = cands[tried[cands]]
            if pick.size == 0:
                working[e] = False
                continue
            best = int(pick[np.argmin(cs.chi2[pick])])
            r = int(c_rec[best])
            extra[r] = True
            off = (
                f"{abs(cand_dres[r]):.3g} m off the others' fix"
                if np.isfinite(cand_dres[r])
                else "diverged with it"
            )
            why[r] = f"{table.sat[r]}: gross error, left out ({off})"
            rows = np.flatnonzero(sub.epoch_index == best)
            next_used[src[rows]] = np.isfinite(cs.residual_m[rows])
            next_dres[src[rows]] = c_dres[rows]
        cand_used, cand_dres = next_used, next_dres  # the next level continues from each best candidate
    extra &= resolved[ep]
    if np.any(resolved):
        eps = np.flatnonzero(resolved)
        sub, src = replicate_epochs(table, eps)
        fin = batch(x0[eps], sub, (base | extra)[src], src)
        sol = _splice(sol, fin, eps, src, why, extra)
    flag = gross & ~resolved
    reasons = np.full(n_ep, "", dtype="<U64")
    for e in np.flatnonzero(flag).tolist():
        reasons[e] = gross_reason(str(table.sat[worst[e]]), float(dres[worst[e]]), limit)
    return with_status(sol, ep, flag, EpochStatus.SUSPECT.value, reasons)


def _splice(
    sol: Solution,
    part: Solution,
    epochs: npt.NDArray[np.int64],
    src: npt.NDArray[np.int64],
    why: npt.NDArray[np.str_],
    left_out: npt.NDArray[np.bool_],
) -> Solution:
    """``sol`` with epochs ``epochs`` replaced by ``part`` (a solution of those epochs, records ``src``), and the
    reasons ``why`` (M,) of the records ``left_out`` (M,)."""
    per_epoch = ("status", "reason", "p_ecef_m", "clock_m", "cov_ecef_m2", "n_sats", "dops", "chi2",
                 "chi2_threshold", "n_iter")  # fmt: skip
    per_record = ("residual_m", "used", "el_rad", "az_rad", "var_m2")
    new: dict[str, npt.NDArray[Any]] = {}
    for name in per_epoch:
        a = getattr(sol, name).copy()
        a[epochs] = getattr(part, name)
        new[name] = a
    for name in per_record:
        a = getattr(sol, name).copy()
        a[src] = getattr(part, name)
        new[name] = a
    rr = (
        np.full(sol.used.shape[0], "", dtype="<U96")
        if sol.record_reason is None
        else sol.record_reason.copy()
    )
    if part.record_reason is not None:
        rr[src] = part.record_reason
    rr[left_out] = why[left_out]
    fields: dict[str, Any] = {**new, "record_reason": rr}
    return replace(sol, **fields)
