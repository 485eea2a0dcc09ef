"""When an estimate can be trusted: one conditioning rule, a pseudorange pre-check, gross errors, history.

Every estimator (WLS, the per-epoch graph, the sliding window) uses these tests, so they agree on every build:

1. **Conditioning** (:func:`normal_rcond`, :func:`well_conditioned`). An epoch's normal matrix
   ``N = J^T W J`` is solved only when the reciprocal condition number of its diagonally equilibrated form,
   ``rcond = lambda_min / lambda_max`` of ``D^-1/2 N D^-1/2`` with ``D = diag(N)`` (eigenvalues by
   ``numpy.linalg.eigvalsh``), is at least :data:`RCOND_MIN`; otherwise the epoch is ``singular``. The decision
   never depends on whether a LAPACK build happens to raise for a singular matrix: ``eigvalsh`` is backward
   stable, so an exactly singular matrix shows ``rcond`` of order ``n eps ~ 1e-15`` on every build, six
   orders of magnitude below the threshold.
2. **Pseudorange pre-check** (:func:`pseudorange_outliers`). Seen from any receiver near the Earth's surface, a
   satellite at radius ``|p_sv|`` is between ``|p_sv| - r_max`` (zenith) and ``sqrt(|p_sv|^2 - r_min^2)``
   (horizon) away, so ``pr + c dt_sv = range + c dt_rx + delays`` confines the receiver clock to an
   interval (inter-system biases are far inside the margin). Records of one epoch whose intervals do not
   meet the common interval of a strict majority of the others (a satellite clock off by a second, a
   corrupted pseudorange) are left out before any iteration, with a reason.
3. **Gross errors** (:func:`deleted_residuals`, :func:`gross_limit_m`, :func:`gross_errors`). The deleted
   residual ``e_i = r_i / (1 - h_ii)`` (``h_ii`` the weighted hat-matrix diagonal) is what record ``i``
   disagrees with the fix of the others, in metres. A record is a blunder (a wrong digit, a broken ephemeris
   or clock), not multipath, when its deleted residual exceeds ``gross_scale`` robust standard deviations of
   the recording's own deleted residuals (so about 50 m in open sky, where they are about 1 m, and 420 m in a
   Hong Kong canyon, where they are about 8 m), and always beyond ``gross_error_m``: NLOS excess delays in urban
   canyons are metres to a few hundred metres. WLS tries to recover such epochs by leaving records out; what
   remains is ``suspect``.
4. **Solution separation** (:func:`separations`, :func:`separation_outliers`; opt-in: ``separation_check``).
   An epoch failing the chi-square test whose fix moves by more than ``separation_limit_m`` when its most
   suspicious record (the largest normalised residual) is left out hangs on that one record: a blunder on a
   record the others barely check (low redundancy) hides from the residual tests but not from the position
   it pulls, so the epoch is ``suspect``, with the satellite and the separation in the reason.
5. **Place** (:func:`place_outliers`). A fix outside the region the pre-check assumes (the other root of a
   geometry with little redundancy, thousands of kilometres inside the Earth) is ``suspect``.
6. **History** (:func:`history_outliers`). A fix whose distance to both its neighbouring fixes exceeds what a
   vehicle can travel in the elapsed time plus the error the fixes can have (``max_range_error_m`` per unit
   PDOP each), while the neighbours agree with each other, is ``suspect``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..gnss.constants import C_MPS, WGS84_A_M, WGS84_F

__all__ = [
    "RCOND_MIN",
    "IntegritySettings",
    "deleted_residuals",
    "gross_errors",
    "gross_limit_m",
    "history_outliers",
    "ill_conditioned",
    "normal_matrices",
    "normal_matrices_clocks",
    "normal_rcond",
    "place_outliers",
    "pseudorange_outliers",
    "separation_outliers",
    "separations",
    "well_conditioned",
]

FloatArray = npt.NDArray[np.float64]

RCOND_MIN = 1e-10
"""Smallest reciprocal condition number (``lambda_min / lambda_max`` of the equilibrated normal matrix) of a
solvable epoch. At the threshold a solve loses 10 of 16 digits (relative error ~ ``eps / rcond = 2e-6``);
exact singularity shows as ``rcond < 1e-14`` on any build; any epoch that passes GDOP <= 30 has ``rcond`` far
above it (unweighted ``rcond >= 1 / (GDOP^2 trace(H^T H)) ~ 1e-5`` for tens of satellites)."""

WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
"""Polar radius of the WGS-84 ellipsoid [m]."""


@dataclass(frozen=True)
class IntegritySettings:
    """Which solutions are trusted: the thresholds of the pre-check, the gross-error and the history tests."""

    pr_check: bool = True
    """Leave out records whose ``pr + c dt_sv`` no geometry reconciles with their epoch's others (test 2)."""
    pr_margin_m: float = 1.0e6
    """Slack on the receiver-clock interval of each record [m]: covers satellites a few degrees below the
    horizon, every atmospheric and multipath delay and the receiver clock's drift within an epoch, so only
    errors of thousands of kilometres (a second of satellite clock is 3e8 m) are caught here."""
    max_height_m: float = 1.0e5
    """Receivers are assumed between 1 km below the polar radius and this far above the equatorial radius
    [m] (ground, vehicles, aircraft)."""
    gross_check: bool = True
    """Test every solution for gross errors (test 3)."""
    gross_error_m: float = 1000.0
    """A record whose deleted residual exceeds this [m] is always a blunder, not multipath: NLOS excess delays
    in urban canyons are metres to a few hundred metres (the largest testable deleted residual over the three
    shared real recordings is 198 m, in Hong Kong; the simulated canyons' NLOS delays reach 320 m)."""
    gross_scale: float = 50.0
    """... and so is one beyond this many robust standard deviations (1.4826 MAD) of the recording's deleted
    residuals: no multipath population has such tails (measured largest: 23 in Hong Kong, 4.5 at GSI, 2.5 at
    Nagoya, at most 18 in the simulated canyons). The limits this gives: 422 m Hong Kong, 53 m GSI, 49 m
    Nagoya."""
    gross_floor_m: float = 30.0
    """The recording-scaled limit is at least this [m] (multipath in open sky reaches tens of metres)."""
    gross_min_records: int = 100
    """Testable records (about ten epochs) a recording needs for its own scale; with fewer the limit is
    ``gross_error_m``."""
    min_redundancy: float = 0.1
    """Records with redundancy ``1 - h_ii`` below this are not tested: their error moves the fix instead of
    showing in the residual, and ``r / (1 - h_ii)`` would amplify their noise more than ``1 / sqrt(0.1) = 3.2``
    times (the history test still sees them)."""
    separation_check: bool = False
    """Test the epochs failing the chi-square test by solution separation (test 4). Off by default: NLOS in
    urban canyons separates fixes as far as blunders do (measured: up to 213 m on the real Hong Kong
    recording, 603 m for one BeiDou NLOS epoch of the demo's simulated ``canyon-regular``, seed 2020, where
    the test would change the demo's table; a +300 m error on one GPS pseudorange: 200-1800 m), so no
    default limit flags the blunders and leaves valid urban input alone (``benchmarks/solution_separation.py``)."""
    separation_limit_m: float = 300.0
    """... flag such an epoch when leaving its most suspicious record out moves the fix more than this [m]:
    above the largest separation of the three shared real recordings (213 m, Hong Kong; 1078 of its 1741
    epochs fail the chi-square test, 47 of them by a separation beyond 100 m, so a tighter bound would flag
    real urban epochs); raise it above the NLOS separations a simulated canyon produces."""
    max_exclusions: int = 2
    """Records WLS may leave out of one epoch to clear a gross error (0: only flag the epoch ``suspect``)."""
    history_check: bool = True
    """Flag fixes inconsistent with their neighbours (test 5)."""
    max_speed_mps: float = 100.0
    """Fastest receiver motion considered [m/s] (360 km/h: road and rail; raise it for aircraft)."""
    max_range_error_m: float = 300.0
    """Largest pseudorange error urban multipath produces [m]; a fix may be off by this times its PDOP."""
    history_max_gap_s: float = 60.0
    """Fixes further apart in time than this are not compared [s]."""

    def __post_init__(self) -> None:
        for name in ("pr_margin_m", "max_height_m", "gross_error_m", "gross_scale", "gross_floor_m",
                     "separation_limit_m", "max_speed_mps", "max_range_error_m", "history_max_gap_s"):  # fmt: skip
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0.0):
                raise ConfigError(f"integrity setting {name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.min_redundancy, (int, float)) and 0.0 < self.min_redundancy < 1.0):
            raise ConfigError(
                f"integrity setting min_redundancy must be in (0, 1), got {self.min_redundancy!r}"
            )
        if self.gross_floor_m > self.gross_error_m:
            raise ConfigError(
                f"integrity setting gross_floor_m ({self.gross_floor_m}) must not exceed gross_error_m "
                f"({self.gross_error_m})"
            )
        if not isinstance(self.gross_min_records, int) or self.gross_min_records < 1:
            raise ConfigError(
                f"integrity setting gross_min_records must be an integer >= 1, got {self.gross_min_records!r}"
            )
        if not isinstance(self.max_exclusions, int) or self.max_exclusions < 0:
            raise ConfigError(
                f"integrity setting max_exclusions must be an integer >= 0, got {self.max_exclusions!r}"
            )


# --- 1. Conditioning -------------------------------------------------------------------------------------


def normal_rcond(nmat: FloatArray) -> FloatArray:
    """Reciprocal condition number of each (diagonally equilibrated) symmetric matrix of ``nmat`` (..., n, n).

    ``rcond = max(lambda_min, 0) / lambda_max`` of ``D^-1/2 N D^-1/2``, ``D = diag(N)``; 0 for a matrix with a
    non-finite entry or a diagonal entry that is not > 0 (a state no measurement sees).
    """
    n = _square_stack(nmat, "normal_rcond")
    out = np.zeros(n.shape[:-2])
    good = _equilibrable(n)
    if np.any(good):
        out[good] = _rcond_of(_equilibrated(n[good]))
    return out


def ill_conditioned(
    nmat: FloatArray, rcond_min: float = RCOND_MIN
) -> tuple[npt.NDArray[np.bool_], FloatArray]:
    """``(bad (...,), rcond (...,))`` of the matrices of ``nmat`` (..., n, n): ``bad`` is exactly
    ``~(normal_rcond(nmat) >= rcond_min)``, ``rcond`` is :func:`normal_rcond` (bit for bit) of every matrix
    not certified well conditioned, NaN for the certified ones (their rcond is not needed: they pass).

    The certificate saves the eigenvalues of almost every matrix: a Cholesky factorisation of ``A - t I``
    (``A`` the equilibrated matrix, lower triangle as ``eigvalsh`` reads it, ``t = 2 n rcond_min + 1e-9``)
    whose pivots all stay > 0 proves ``lambda_min(A) >= t - ||E||`` (``E`` its backward error, ~``n^2 eps``),
    and ``lambda_max(A) <= trace(A) = n``; ``eigvalsh`` errs by ~``n eps`` more, so its
    ``rcond = lambda_min / lambda_max >= 2 rcond_min`` and the rule's answer is "solvable" on any build.
    Matrices the certificate does not clear get ``eigvalsh`` as in :func:`normal_rcond`.
    """
    n = _square_stack(nmat, "ill_conditioned")
    rcond = np.zeros(n.shape[:-2])
    bad = np.ones(n.shape[:-2], dtype=bool)
    good = _equilibrable(n)
    if np.all(good):  # the usual case: no copy of the stack
        a = _equilibrated(n.reshape(-1, *n.shape[-2:]))
        certified = _cholesky_certified(a, 2.0 * a.shape[-1] * rcond_min + 1e-9)
        if np.all(certified):
            return np.zeros(n.shape[:-2], dtype=bool), np.full(n.shape[:-2], np.nan)
    if np.any(good):
        a = _equilibrated(n[good])
        certified = _cholesky_certified(a, 2.0 * a.shape[-1] * rcond_min + 1e-9)
        sub = np.full(a.shape[:-2], np.nan)
        sub_bad = np.zeros(a.shape[:-2], dtype=bool)
        if not np.all(certified):
            rc = _rcond_of(a[~certified])
            sub[~certified] = rc
            sub_bad[~certified] = ~(rc >= rcond_min)
        rcond[good] = sub
        bad[good] = sub_bad
    return bad, rcond


def well_conditioned(nmat: FloatArray, rcond_min: float = RCOND_MIN) -> npt.NDArray[np.bool_]:
    """(...,) the matrices of ``nmat`` (..., n, n) that may be solved: :func:`normal_rcond` >= ``rcond_min``
    (decided through :func:`ill_conditioned`, which skips the eigenvalues of the certified ones)."""
    return ~ill_conditioned(nmat, rcond_min)[0]


def _square_stack(nmat: FloatArray, name: str) -> FloatArray:
    n = np.asarray(nmat, dtype=np.float64)
    if n.ndim < 2 or n.shape[-1] != n.shape[-2]:
        raise ValueError(f"{name} needs (..., n, n) matrices, got shape {n.shape}")
    return n


def _equilibrable(n: FloatArray) -> npt.NDArray[np.bool_]:
    """(...,) matrices with finite entries and a diagonal > 0 (the others have rcond 0)."""
    d = np.diagonal(n, axis1=-2, axis2=-1)
    return np.asarray(np.all(np.isfinite(n), axis=(-2, -1)) & np.all(d > 0.0, axis=-1))


def _equilibrated(ng: FloatArray) -> FloatArray:
    """``D^-1/2 N D^-1/2`` of each matrix of ``ng`` (G, n, n)."""
    s = 1.0 / np.sqrt(np.diagonal(ng, axis1=-2, axis2=-1))
    return ng * s[..., :, None] * s[..., None, :]


def _rcond_of(a: FloatArray) -> FloatArray:
    """``max(lambda_min, 0) / lambda_max`` of each equilibrated matrix of ``a`` (G, n, n), by ``eigvalsh``."""
    lam = np.linalg.eigvalsh(a)
    return np.asarray(np.maximum(lam[..., 0], 0.0) / lam[..., -1])


def _cholesky_certified(a: FloatArray, t: float) -> npt.NDArray[np.bool_]:
    """(G,) the matrices of ``a`` (G, n, n) for which the Cholesky factorisation of ``A - t I`` (lower
    triangle) completes with every pivot > 0, batched over G (a NaN pivot fails)."""
    g, n = a.shape[0], a.shape[-1]
    lo = np.zeros_like(a)
    ok = np.ones(g, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for j in range(n):
            row = lo[:, j, :j]
            piv = a[:, j, j] - t - np.einsum("gk,gk->g", row, row)
            ok &= piv > 0.0
            ljj = np.sqrt(np.where(ok, piv, 1.0))
            lo[:, j, j] = ljj
            if j + 1 < n:
                lo[:, j + 1 :, j] = (
                    a[:, j + 1 :, j] - np.einsum("gik,gk->gi", lo[:, j + 1 :, :j], row)
                ) / ljj[:, None]
    return ok


def normal_matrices(
    jac: FloatArray,
    w: FloatArray,
    group: npt.NDArray[np.int64],
    n_groups: int,
    r: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Normal equations ``N_g = sum_i w_i J_i^T J_i`` and ``b_g = sum_i w_i J_i^T r_i`` of each group.

    ``jac`` (M, n) rows, ``w`` (M,) weights, ``group`` (M,) group of each row (< ``n_groups``), ``r`` (M,)
    residuals (zeros when omitted). Returns ``(N (G, n, n), b (G, n))``.
    """
    nx = jac.shape[1]
    nmat = np.zeros((n_groups, nx, nx))
    rhs = np.zeros((n_groups, nx))
    wj = jac * w[:, None]
    for a in range(nx):
        if r is not None:
            rhs[:, a] = np.bincount(group, weights=wj[:, a] * r, minlength=n_groups)
        for b in range(a, nx):
            col = np.bincount(group, weights=wj[:, a] * jac[:, b], minlength=n_groups)
            nmat[:, a, b] = col
            nmat[:, b, a] = col
    return nmat, rhs


def normal_matrices_clocks(
    j_pos: FloatArray,
    sys_col: npt.NDArray[np.int64],
    n_systems: int,
    w: FloatArray,
    group: npt.NDArray[np.int64],
    n_groups: int,
    r: FloatArray | None = None,
    clock_sign: float = -1.0,
) -> tuple[FloatArray, FloatArray]:
    """:func:`normal_matrices` of the rows ``J_i = [j_pos_i, clock_sign * onehot(sys_col_i)]`` (a position
    Jacobian and one receiver clock per constellation), bit for bit, from the products that are not zero.

    ``j_pos`` (M, 3), ``sys_col`` (M,) in ``0 .. n_systems - 1``, ``clock_sign`` +1 or -1. A clock column is
    ``clock_sign`` on the records of its system and 0 elsewhere, so its sums run over those records only:
    the same products in the same order, less terms that are exactly zero (which change no sum). With a
    non-finite input (where ``0 * inf`` would count) the full :func:`normal_matrices` is used.
    """
    nx = 3 + n_systems
    finite = bool(np.all(np.isfinite(j_pos)) and np.all(np.isfinite(w)))
    if r is not None:
        finite = finite and bool(np.all(np.isfinite(r)))
    if not finite or abs(clock_sign) != 1.0:
        jac = np.zeros((j_pos.shape[0], nx))
        jac[:, :3] = j_pos
        jac[np.arange(j_pos.shape[0]), 3 + sys_col] = clock_sign
        return normal_matrices(jac, w, group, n_groups, r)
    nmat = np.zeros((n_groups, nx, nx))
    rhs = np.zeros((n_groups, nx))
    wj = j_pos * w[:, None]
    wjt = np.ascontiguousarray(wj.T)
    jt = np.ascontiguousarray(j_pos.T)
    for a in range(3):
        if r is not None:
            rhs[:, a] = np.bincount(group, weights=wjt[a] * r, minlength=n_groups)
        for b in range(a, 3):
            col = np.bincount(group, weights=wjt[a] * jt[b], minlength=n_groups)
            nmat[:, a, b] = col
            nmat[:, b, a] = col
    for j in range(n_systems):
        sel = np.flatnonzero(sys_col == j)
        if sel.size == 0:
            continue
        g = group[sel]
        wc = clock_sign * w[sel]  # the clock column of wj = J * w
        for a in range(3):
            col = np.bincount(g, weights=wjt[a][sel] * clock_sign, minlength=n_groups)
            nmat[:, a, 3 + j] = col
            nmat[:, 3 + j, a] = col
        nmat[:, 3 + j, 3 + j] = np.bincount(g, weights=wc * clock_sign, minlength=n_groups)
        if r is not None:
            rhs[:, 3 + j] = np.bincount(g, weights=wc * r[sel], minlength=n_groups)
    return nmat, rhs


# --- 2. Pseudorange pre-check ------------------------------------------------------------------------------


def pseudorange_outliers(
    pr_m: FloatArray,
    dt_sv_s: FloatArray,
    p_sv_ecef_m: FloatArray,
    group: npt.NDArray[np.int64],
    candidate: npt.NDArray[np.bool_],
    label: npt.NDArray[np.str_],
    settings: IntegritySettings = IntegritySettings(),
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.str_]]:
    """Records no receiver geometry reconciles with the others of their group (an epoch).

    ``pr_m`` (M,) pseudoranges (group delays applied), ``dt_sv_s`` (M,) satellite clocks, ``p_sv_ecef_m``
    (M, 3) satellite positions, ``group`` (M,) epoch of each record, ``candidate`` (M,) the records
    to test, ``label`` (M,) satellite names for the reasons. A candidate with a non-finite value is an
    outlier. Within a group, each record confines the receiver clock to ``[q - range_max, q - range_min]``
    (``q = pr + c dt_sv``) widened by ``pr_margin_m``; the records outside the largest set whose intervals
    share a point are outliers when that set is a strict majority. Without one (two records that disagree)
    nothing is left out here: the estimator's exclusion search decides. Returns ``(outlier (M,), reason (M,))``.
    """
    m = pr_m.shape[0]
    bad = np.zeros(m, dtype=bool)
    reason = np.full(m, "", dtype="<U96")
    cand = np.asarray(candidate, dtype=bool)
    finite = np.isfinite(pr_m) & np.isfinite(dt_sv_s) & np.all(np.isfinite(p_sv_ecef_m), axis=1)
    nonfinite = cand & ~finite
    bad[nonfinite] = True
    reason[nonfinite] = "non-finite pseudorange, satellite position or clock"
    rec = np.flatnonzero(cand & finite)
    if rec.size == 0:
        return bad, reason
    q = pr_m[rec] + C_MPS * dt_sv_s[rec]
    r_sv = np.linalg.norm(p_sv_ecef_m[rec], axis=1)
    r_min = WGS84_B_M - 1000.0
    r_max = WGS84_A_M + settings.max_height_m
    range_min = r_sv - r_max
    range_max = np.sqrt(np.maximum(r_sv * r_sv - r_min * r_min, 0.0))
    lo = q - range_max - settings.pr_margin_m
    hi = q - range_min + settings.pr_margin_m
    order = np.argsort(group[rec], kind="stable")
    rec, lo, hi = rec[order], lo[order], hi[order]
    g = group[rec]
    starts = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
    ends = np.r_[starts[1:], rec.size]
    max_lo = np.maximum.reduceat(lo, starts)
    min_hi = np.minimum.reduceat(hi, starts)
    for k in np.flatnonzero(max_lo > min_hi).tolist():
        s0, s1 = int(starts[k]), int(ends[k])
        glo, ghi = lo[s0:s1], hi[s0:s1]
        # The point covered by most intervals is one of their lower ends.
        cover = (glo[None, :] <= glo[:, None]) & (ghi[None, :] >= glo[:, None])
        counts = cover.sum(axis=1)
        best = int(np.argmax(counts))
        n_in, n_all = int(counts[best]), s1 - s0
        rows = rec[s0:s1]
        if n_in > n_all - n_in:
            point = glo[best]
            out = ~cover[best]
            off = np.maximum(glo - point, point - ghi) + settings.pr_margin_m
            for j in np.flatnonzero(out).tolist():
                bad[rows[j]] = True
                reason[rows[j]] = (
                    f"{label[rows[j]]}: pr + c*dt_sv {off[j]:.3g} m off the {n_in} others of its epoch "
                    "(beyond any geometry)"
                )
    return bad, reason


# --- 3. Gross errors ----------------------------------------------------------------------------------------


def _design(
    el: FloatArray,
    az: FloatArray,
    sys_col: npt.NDArray[np.int64],
    var_m2: FloatArray,
    e: npt.NDArray[np.int64],
    n_epochs: int,
    n_systems: int,
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.int64], FloatArray]:
    """Rows ``H_i = [e_enu(el, az), one-hot clock]``, weights ``1 / var``, epochs and ``Q = (H^T W H)^-1`` of
    each epoch (NaN where the geometry fails :func:`well_conditioned`) of the records given."""
    nx = 3 + n_systems
    ce = np.cos(el)
    h = np.zeros((el.size, nx))
    h[:, 0], h[:, 1], h[:, 2] = ce * np.sin(az), ce * np.cos(az), np.sin(el)
    h[np.arange(el.size), 3 + sys_col] = 1.0
    w = 1.0 / var_m2
    nmat, _ = normal_matrices_clocks(h[:, :3], sys_col, n_systems, w, e, n_epochs, clock_sign=1.0)
    present = np.zeros((n_epochs, n_systems), dtype=bool)
    present[e, sys_col] = True
    for j in range(n_systems):
        nmat[~present[:, j], 3 + j, 3 + j] = 1.0  # absent clock: decoupled, no effect on h_ii
    has = np.bincount(e, minlength=n_epochs) > 0
    solvable = has & well_conditioned(nmat)
    q = np.full_like(nmat, np.nan)
    if np.any(solvable):
        q[solvable] = np.linalg.inv(nmat[solvable])
    return h, w, e, q


def deleted_residuals(
    residual_m: FloatArray,
    var_m2: FloatArray,
    el_rad: FloatArray,
    az_rad: FloatArray,
    sys_col: npt.NDArray[np.int64],
    epoch_index: npt.NDArray[np.int64],
    used: npt.NDArray[np.bool_],
    n_epochs: int,
    n_systems: int,
) -> tuple[FloatArray, FloatArray]:
    """Deleted residual ``r_i / (1 - h_ii)`` [m] and redundancy ``1 - h_ii`` of each used record.

    ``h_ii = w_i H_i (H^T W H)^-1 H_i^T`` with the rows ``H_i = [e_enu(el, az), one-hot clock]`` of the
    record's epoch (the geometry the estimator used, Earth rotation neglected) and ``w = 1 / var``. NaN for
    records not used or in an epoch whose geometry fails :func:`well_conditioned`.
    """
    m = residual_m.shape[0]
    dres = np.full(m, np.nan)
    red = np.full(m, np.nan)
    rec = np.flatnonzero(used & np.isfinite(residual_m) & np.isfinite(var_m2) & (var_m2 > 0.0))
    if rec.size == 0:
        return dres, red
    h, w, e, q = _design(el_rad[rec], az_rad[rec], sys_col[rec], var_m2[rec], epoch_index[rec], n_epochs,
                         n_systems)  # fmt: skip
    hii = np.einsum("ia,iab,ib->i", h, q[e], h) * w
    r_red = 1.0 - hii
    red[rec] = r_red
    with np.errstate(divide="ignore", invalid="ignore"):
        dres[rec] = np.where(r_red > 0.0, residual_m[rec] / r_red, np.nan)
    return dres, red


def separations(
    residual_m: FloatArray,
    var_m2: FloatArray,
    el_rad: FloatArray,
    az_rad: FloatArray,
    sys_col: npt.NDArray[np.int64],
    epoch_index: npt.NDArray[np.int64],
    used: npt.NDArray[np.bool_],
    n_epochs: int,
    n_systems: int,
) -> FloatArray:
    """How far leaving each used record out moves its epoch's position [m] (the solution separation).

    ``|dp_i| = |[Q H_i^T w_i r_i / (1 - h_ii)]_pos|`` with ``Q = (H^T W H)^-1`` and the rows of
    :func:`deleted_residuals`: the exact change of the linearised weighted least-squares position when record
    ``i`` is removed (the deleted residual times the record's gain on the position). NaN for records not used,
    of an epoch whose geometry fails :func:`well_conditioned`, or with no redundancy (``1 - h_ii <= 1e-9``: the
    only record of its clock, which leaving out does not move the position).
    """
    m = residual_m.shape[0]
    sep = np.full(m, np.nan)
    rec = np.flatnonzero(used & np.isfinite(residual_m) & np.isfinite(var_m2) & (var_m2 > 0.0))
    if rec.size == 0:
        return sep
    h, w, e, q = _design(el_rad[rec], az_rad[rec], sys_col[rec], var_m2[rec], epoch_index[rec], n_epochs,
                         n_systems)  # fmt: skip
    gain = np.einsum("iab,ib->ia", q[e][:, :3, :], h) * w[:, None]  # (R, 3): d p / d r_i
    r_red = 1.0 - np.einsum("ia,iab,ib->i", h, q[e], h) * w
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.linalg.norm(gain, axis=1) * np.abs(residual_m[rec]) / r_red
    sep[rec] = np.where(r_red > 1e-9, d, np.nan)
    return sep


def _testable(
    deleted_m: FloatArray, redundancy: FloatArray, settings: IntegritySettings
) -> npt.NDArray[np.bool_]:
    return np.asarray(
        np.isfinite(deleted_m) & (np.nan_to_num(redundancy, nan=0.0) >= settings.min_redundancy)
    )


def gross_limit_m(
    deleted_m: FloatArray, redundancy: FloatArray, settings: IntegritySettings = IntegritySettings()
) -> float:
    """The gross-error limit of a recording [m]: ``gross_scale`` robust standard deviations (1.4826 MAD) of
    its testable deleted residuals, within ``[gross_floor_m, gross_error_m]`` (``gross_error_m`` with fewer
    than ``gross_min_records`` testable records)."""
    d = deleted_m[_testable(deleted_m, redundancy, settings)]
    if d.size < settings.gross_min_records:
        return float(settings.gross_error_m)
    sigma = 1.4826 * float(np.median(np.abs(d - np.median(d))))
    return float(np.clip(settings.gross_scale * sigma, settings.gross_floor_m, settings.gross_error_m))


def gross_errors(
    deleted_m: FloatArray,
    redundancy: FloatArray,
    epoch_index: npt.NDArray[np.int64],
    n_epochs: int,
    limit_m: float,
    settings: IntegritySettings = IntegritySettings(),
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.int64]]:
    """Epochs with a testable record whose deleted residual exceeds ``limit_m`` (:func:`gross_limit_m`).

    Returns ``(gross (E,), worst (E,))``: the record with the largest testable deleted residual of each
    epoch (-1 where none is testable).
    """
    testable = _testable(deleted_m, redundancy, settings)
    mag = np.where(testable, np.abs(np.nan_to_num(deleted_m, nan=0.0)), -1.0)
    worst = np.full(n_epochs, -1, dtype=np.int64)
    best_mag = np.full(n_epochs, -1.0)
    np.maximum.at(best_mag, epoch_index, mag)
    hit = testable & (mag == best_mag[epoch_index]) & (mag >= 0.0)
    idx = np.flatnonzero(hit)
    worst[epoch_index[idx[::-1]]] = idx[::-1]  # the first such record of each epoch
    gross = best_mag > limit_m
    return gross, worst


def separation_outliers(
    residual_m: FloatArray,
    var_m2: FloatArray,
    el_rad: FloatArray,
    az_rad: FloatArray,
    sys_col: npt.NDArray[np.int64],
    epoch_index: npt.NDArray[np.int64],
    used: npt.NDArray[np.bool_],
    n_systems: int,
    failing: npt.NDArray[np.bool_],
    label: npt.NDArray[np.str_],
    settings: IntegritySettings = IntegritySettings(),
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.str_]]:
    """Epochs ``failing`` (E,) the chi-square test whose fix hangs on one record (test 4 of the module docstring).

    In each such epoch the most suspicious record is the testable one (redundancy ``1 - h_ii`` at least
    ``min_redundancy``) with the largest normalised residual ``|r_i| / sqrt(var_i (1 - h_ii))``; the epoch is an
    outlier when leaving that record out moves the position (:func:`separations`) more than
    ``separation_limit_m``. Arguments as for :func:`deleted_residuals`, ``label`` (M,) satellite names.
    Returns ``(outlier (E,), reason (E,))``.
    """
    n_epochs = failing.shape[0]
    out = np.zeros(n_epochs, dtype=bool)
    reason = np.full(n_epochs, "", dtype="<U96")
    sel = used & failing[epoch_index]
    if not np.any(sel):
        return out, reason
    args = (residual_m, var_m2, el_rad, az_rad, sys_col, epoch_index, sel, n_epochs, n_systems)
    sep = separations(*args)
    _, red = deleted_residuals(*args)
    testable = np.isfinite(sep) & (np.nan_to_num(red, nan=0.0) >= settings.min_redundancy)
    with np.errstate(divide="ignore", invalid="ignore"):
        wtest = np.where(testable, np.abs(residual_m) / np.sqrt(var_m2 * red), -1.0)
    best = np.full(n_epochs, -1.0)
    np.maximum.at(best, epoch_index, wtest)
    hit = np.flatnonzero(testable & (wtest == best[epoch_index]) & (sep > settings.separation_limit_m))
    for r in hit.tolist():
        e = int(epoch_index[r])
        if out[e]:
            continue
        out[e] = True
        reason[e] = (
            f"solution separation: leaving {label[r]} out moves the fix {sep[r]:.3g} m "
            f"(limit {settings.separation_limit_m:.3g} m)"
        )
    return out, reason


# --- 5. History ---------------------------------------------------------------------------------------------


def place_outliers(
    p_ecef_m: FloatArray, ok: npt.NDArray[np.bool_], settings: IntegritySettings = IntegritySettings()
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.str_]]:
    """Fixes ``p_ecef_m`` (E, 3) of the ``ok`` epochs where no receiver can be, with a reason per epoch.

    The same region as the pseudorange pre-check: between 1 km below the polar radius and ``max_height_m``
    above the equatorial radius. With little or no redundancy (as many satellites as unknowns) Gauss-Newton
    can converge to the other root of the range equations, thousands of kilometres inside the Earth or out in
    space, with residuals as small as the true root's; such a fix is ``suspect``, never ``ok``.
    """
    n = p_ecef_m.shape[0]
    why = np.full(n, "", dtype="<U80")
    r = np.linalg.norm(np.nan_to_num(p_ecef_m, nan=0.0), axis=1)
    r_min = WGS84_B_M - 1000.0
    r_max = WGS84_A_M + settings.max_height_m
    low = ok & (r < r_min)
    high = ok & (r > r_max)
    for e in np.flatnonzero(low).tolist():
        why[e] = f"fix {(WGS84_B_M - r[e]) / 1000.0:.0f} km below the Earth's surface: no receiver is there"
    for e in np.flatnonzero(high).tolist():
        why[e] = (
            f"fix {(r[e] - WGS84_A_M) / 1000.0:.0f} km above the Earth's surface (beyond max_height_m = "
            f"{settings.max_height_m:g} m): no receiver is there"
        )
    return np.asarray(low | high), why


def history_outliers(
    t_s: FloatArray,
    p_ecef_m: FloatArray,
    pdop: FloatArray,
    ok: npt.NDArray[np.bool_],
    settings: IntegritySettings = IntegritySettings(),
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.str_]]:
    """Fixes inconsistent with the recording's own history (test 5 of the module docstring).

    Fixes ``i`` and ``j`` are consistent when ``|p_i - p_j| <= max_speed_mps |t_i - t_j| +
    max_range_error_m (PDOP_i + PDOP_j)`` (untested when more than ``history_max_gap_s`` apart or a PDOP is
    unknown). A fix is an outlier when it is inconsistent with both its neighbouring fixes (the previous and
    the next; the two next or the two previous at the ends) while those two are consistent with each other.
    Returns ``(outlier (E,), reason (E,))``.
    """
    n = t_s.shape[0]
    out = np.zeros(n, dtype=bool)
    reason = np.full(n, "", dtype="<U64")
    idx = np.flatnonzero(ok & np.all(np.isfinite(p_ecef_m), axis=1))
    if idx.size < 3:
        return out, reason
    k = np.arange(idx.size)
    a = np.clip(k - 1, 0, idx.size - 1)
    b = np.clip(k + 1, 0, idx.size - 1)
    a[0], b[0] = 1, 2
    a[-1], b[-1] = idx.size - 3, idx.size - 2
    i, ia, ib = idx, idx[a], idx[b]

    def excess(u: npt.NDArray[np.int64], v: npt.NDArray[np.int64]) -> tuple[FloatArray, FloatArray]:
        dt = np.abs(t_s[u] - t_s[v])
        allowed = settings.max_speed_mps * dt + settings.max_range_error_m * (pdop[u] + pdop[v])
        allowed = np.where(dt <= settings.history_max_gap_s, allowed, np.nan)
        return np.linalg.norm(p_ecef_m[u] - p_ecef_m[v], axis=1), allowed

    d_a, al_a = excess(i, ia)
    d_b, al_b = excess(i, ib)
    d_ab, al_ab = excess(ia, ib)
    with np.errstate(invalid="ignore"):
        hit = (d_a > al_a) & (d_b > al_b) & (d_ab <= al_ab)
    for j in np.flatnonzero(hit).tolist():
        e = int(i[j])
        out[e] = True
        reason[e] = (
            f"jump {min(d_a[j], d_b[j]):.3g} m to both neighbours (allowed {max(al_a[j], al_b[j]):.3g} m)"
        )
    return out, reason
