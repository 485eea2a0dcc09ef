"""Evaluation metrics: positioning errors against truth, visibility accuracy, NLOS correction, satellite counts.

Pure functions on arrays; the dictionaries they return are the sections of ``metrics.json`` (ARCHITECTURE.md,
result folder contract), with exactly the contract's keys. A statistic over an empty set is ``None`` (JSON
``null``), never 0, so that "no data" cannot be mistaken for "no error".

Positioning (per method, over the E_t epochs that have truth):

- horizontal error ``e_2d = |(e, n)|`` and ``e_3d = |(e, n, u)|`` of the ENU error at the truth position;
- ``mean_2d_m``, ``std_2d_m`` (population, ddof = 0), ``max_2d_m``, ``rms_2d_m = sqrt(mean(e_2d^2))``,
  ``p95_2d_m`` (linear interpolation between order statistics, ``numpy.percentile``) over the solved ones;
- ``availability = solved / E_t`` (0..1) and ``epochs_solved``.

Covariance consistency (per method, over the solved epochs with truth; :func:`consistency_metrics`), from the
horizontal block ``P`` of the reported position covariance rotated to ENU and the horizontal error ``e``:

- ``nees_2d = e^T P^-1 e`` (chi-square with 2 degrees of freedom when the covariance is honest: mean 2);
- ``coverage_95_2d``: the fraction with ``nees_2d <= chi2_2(0.95) = -2 ln 0.05 = 5.991``, i.e. inside the
  reported 95 % error ellipse (0.95 when honest; much less: the covariance is too small). An epoch whose
  covariance is missing, not finite or not positive definite counts as outside (it reported no usable
  uncertainty) and is left out of the mean NEES;
- ``mean_nees_2d``: the mean of ``nees_2d``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from ...gnss.frames import ecef_to_llh

__all__ = [
    "CHI2_2DOF_95",
    "CONSISTENCY_KEYS",
    "POSITIONING_KEYS",
    "consistency_metrics",
    "enu_covariances",
    "enu_errors",
    "nlos_correction_metrics",
    "positioning_metrics",
    "satellite_metrics",
    "visibility_metrics",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

POSITIONING_KEYS = (
    "mean_2d_m",
    "std_2d_m",
    "max_2d_m",
    "rms_2d_m",
    "p95_2d_m",
    "mean_3d_m",
    "availability",
    "epochs_solved",
)
"""Keys of one method's entry in ``metrics.json``, in the contract's order."""


CONSISTENCY_KEYS = ("coverage_95_2d", "mean_nees_2d")
"""Keys :func:`consistency_metrics` adds to a method's entry in ``metrics.json``."""

CHI2_2DOF_95 = -2.0 * float(np.log(0.05))
"""95 % quantile of the chi-square distribution with 2 degrees of freedom (5.991)."""


def enu_covariances(cov_ecef_m2: npt.ArrayLike, p_ecef_m: npt.ArrayLike) -> FloatArray:
    """Covariances ``(E, 3, 3)`` [m^2] rotated from ECEF to the ENU frame at ``p_ecef_m`` ``(E, 3)``.

    ``C_enu = R C_ecef R^T`` with ``R`` the rows of :func:`skyfactor.gnss.frames.rot_enu_ecef`; NaN rows of
    ``p_ecef_m`` give NaN matrices.
    """
    cov = np.asarray(cov_ecef_m2, dtype=np.float64).reshape(-1, 3, 3)
    p = np.atleast_2d(np.asarray(p_ecef_m, dtype=np.float64))
    out = np.full(cov.shape, np.nan)
    ok = np.all(np.isfinite(p), axis=1)
    if not np.any(ok):
        return out
    r = _rot_enu_ecef(p[ok])
    out[ok] = np.einsum("eij,ejk,elk->eil", r, cov[ok], r)
    return out


def _rot_enu_ecef(p_ecef_m: FloatArray) -> FloatArray:
    """(E, 3, 3) rows of R_enu_ecef at each ECEF point (skyfactor.gnss.frames.rot_enu_ecef, vectorised)."""
    llh = np.atleast_2d(ecef_to_llh(p_ecef_m))
    lat, lon = llh[:, 0], llh[:, 1]
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    return np.stack(
        [
            np.stack([-so, co, np.zeros_like(so)], axis=1),
            np.stack([-sl * co, -sl * so, cl], axis=1),
            np.stack([cl * co, cl * so, sl], axis=1),
        ],
        axis=1,
    )


def consistency_metrics(
    err_enu_m: npt.ArrayLike, cov_enu_m2: npt.ArrayLike, has_truth: npt.ArrayLike, solved: npt.ArrayLike
) -> dict[str, Any]:
    """Horizontal covariance consistency of one method (module docstring): ``coverage_95_2d``, ``mean_nees_2d``.

    ``err_enu_m`` ``(E, 3)`` ENU errors, ``cov_enu_m2`` ``(E, 3, 3)`` (or ``(E, 2, 2)``) reported covariances in
    the same frame; over the epochs that are solved, have truth and a finite error. None when there are none.
    """
    err = np.atleast_2d(np.asarray(err_enu_m, dtype=np.float64))
    cov = np.asarray(cov_enu_m2, dtype=np.float64)
    cov = cov.reshape(-1, *cov.shape[-2:])[:, :2, :2]
    sel = (
        np.asarray(solved, dtype=bool) & np.asarray(has_truth, dtype=bool) & np.all(np.isfinite(err), axis=1)
    )
    if not np.any(sel):
        return {"coverage_95_2d": None, "mean_nees_2d": None}
    e, p = err[sel, :2], cov[sel]
    a, b, d = p[:, 0, 0], 0.5 * (p[:, 0, 1] + p[:, 1, 0]), p[:, 1, 1]
    det = a * d - b * b
    usable = np.isfinite(a) & np.isfinite(b) & np.isfinite(d) & (a > 0.0) & (det > 0.0)
    nees = np.full(e.shape[0], np.inf)
    eu, au, bu, du, detu = e[usable], a[usable], b[usable], d[usable], det[usable]
    nees[usable] = (du * eu[:, 0] ** 2 - 2.0 * bu * eu[:, 0] * eu[:, 1] + au * eu[:, 1] ** 2) / detu
    return {
        "coverage_95_2d": float(np.mean(nees <= CHI2_2DOF_95)),
        "mean_nees_2d": float(np.mean(nees[usable])) if np.any(usable) else None,
    }


def enu_errors(p_est_ecef_m: npt.ArrayLike, p_true_ecef_m: npt.ArrayLike) -> FloatArray:
    """ENU errors ``(E, 3)`` [m] of estimates ``(E, 3)`` against truth ``(E, 3)``, in each truth point's frame.

    NaN rows (no estimate or no truth) give NaN rows.
    """
    est = np.atleast_2d(np.asarray(p_est_ecef_m, dtype=np.float64))
    tru = np.atleast_2d(np.asarray(p_true_ecef_m, dtype=np.float64))
    out = np.full(est.shape, np.nan)
    ok = np.all(np.isfinite(est), axis=1) & np.all(np.isfinite(tru), axis=1)
    if not np.any(ok):
        return out
    r = _rot_enu_ecef(tru[ok])
    out[ok] = np.einsum("eij,ej->ei", r, est[ok] - tru[ok])
    return out


def positioning_metrics(
    err_enu_m: npt.ArrayLike, has_truth: npt.ArrayLike, solved: npt.ArrayLike
) -> dict[str, Any]:
    """One method's entry of ``metrics.json`` from per-epoch ENU errors ``(E, 3)``.

    ``has_truth`` ``(E,)``: the epoch has a truth position; ``solved`` ``(E,)``: the method produced a
    solution. Errors are taken over epochs with both; the availability is over epochs with truth (over all
    epochs when none has truth, and then the error statistics are None).
    """
    err = np.atleast_2d(np.asarray(err_enu_m, dtype=np.float64))
    truth = np.asarray(has_truth, dtype=bool)
    ok = np.asarray(solved, dtype=bool)
    base = truth if np.any(truth) else np.ones_like(truth)
    n_base = int(base.sum())
    n_solved = int((ok & base).sum())
    sel = ok & truth & np.all(np.isfinite(err), axis=1)
    e2 = np.hypot(err[sel, 0], err[sel, 1])
    e3 = np.linalg.norm(err[sel], axis=1)
    has = e2.size > 0
    return {
        "mean_2d_m": float(np.mean(e2)) if has else None,
        "std_2d_m": float(np.std(e2)) if has else None,
        "max_2d_m": float(np.max(e2)) if has else None,
        "rms_2d_m": float(np.sqrt(np.mean(e2**2))) if has else None,
        "p95_2d_m": float(np.percentile(e2, 95.0)) if has else None,
        "mean_3d_m": float(np.mean(e3)) if has else None,
        "availability": (n_solved / n_base) if n_base else None,
        "epochs_solved": n_solved,
    }


def visibility_metrics(predicted_nlos: npt.ArrayLike, true_class: npt.ArrayLike) -> dict[str, Any]:
    """LOS / NLOS classification accuracy over records with a decided class and a received-signal truth.

    ``predicted_nlos`` ``(M,)``: 1 / True for NLOS, 0 / False for LOS, and -1 (or any other value) where
    undecided (not counted). ``true_class`` ``(M,)``: ``'los'``, ``'nlos'``, anything else is not counted
    (``'blocked'``, ``''``). ``los_accuracy`` = fraction of true-LOS records called LOS.
    """
    pred = np.asarray(predicted_nlos)
    if pred.dtype == np.bool_:
        pred = pred.astype(np.int64)
    cls = np.asarray(true_class).astype(str)
    decided = (pred == 0) | (pred == 1)
    los = decided & (cls == "los")
    nlos = decided & (cls == "nlos")
    n_los, n_nlos = int(los.sum()), int(nlos.sum())
    return {
        "los_accuracy": float(np.mean(pred[los] == 0)) if n_los else None,
        "nlos_accuracy": float(np.mean(pred[nlos] == 1)) if n_nlos else None,
        "los_total": n_los,
        "nlos_total": n_nlos,
    }


def nlos_correction_metrics(
    reflection_delay_m: npt.ArrayLike, nlos_excess_m: npt.ArrayLike
) -> dict[str, Any]:
    """Error of the NLOS delay corrections over records where both are finite (pass only corrected NLOS)."""
    est = np.asarray(reflection_delay_m, dtype=np.float64)
    tru = np.asarray(nlos_excess_m, dtype=np.float64)
    sel = np.isfinite(est) & np.isfinite(tru)
    err = np.abs(est[sel] - tru[sel])
    n = int(err.size)
    return {
        "count": n,
        "median_abs_error_m": float(np.median(err)) if n else None,
        "mean_abs_error_m": float(np.mean(err)) if n else None,
    }


def _count_stats(n: FloatArray) -> dict[str, Any]:
    if n.size == 0:
        return {"mean": None, "std": None, "max": None, "min": None}
    return {"mean": float(np.mean(n)), "std": float(np.std(n)), "max": int(np.max(n)), "min": int(np.min(n))}


def satellite_metrics(
    n_los: npt.ArrayLike | None, n_nlos: npt.ArrayLike | None, n_all: npt.ArrayLike
) -> dict[str, Any]:
    """Satellite-number statistics over epochs (the paper's satellite tables): ``(E,)`` counts per epoch.

    ``n_los`` / ``n_nlos`` None when the recording has no classification (their statistics are then None).
    ``nlos_fraction = sum(n_nlos) / sum(n_los + n_nlos)``.
    """
    all_ = np.asarray(n_all, dtype=np.float64)
    out: dict[str, Any] = {}
    if n_los is None or n_nlos is None:
        out["los"] = _count_stats(np.zeros(0))
        out["nlos"] = _count_stats(np.zeros(0))
        out["all"] = _count_stats(all_)
        out["nlos_fraction"] = None
        return out
    los = np.asarray(n_los, dtype=np.float64)
    nlos = np.asarray(n_nlos, dtype=np.float64)
    out["los"] = _count_stats(los)
    out["nlos"] = _count_stats(nlos)
    out["all"] = _count_stats(all_)
    tot = float(los.sum() + nlos.sum())
    out["nlos_fraction"] = float(nlos.sum()) / tot if tot > 0 else None
    return out
