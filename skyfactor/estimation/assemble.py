"""One :class:`~skyfactor.estimation.solution.Solution` from the per-epoch arrays of a sequential estimator.

The sliding window and the GNSS/INS window fill the same arrays epoch by epoch (status, position, clocks,
covariance, residuals); this turns them into the solution every estimator returns, with the fields of
non-``ok`` epochs blanked, the DOPs of the records used and the chi-square threshold of each epoch's
degrees of freedom.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..gnss.epoch import MeasurementTable
from .solution import EpochStatus, Estimator, Solution
from .wls import batched_dops, chi2_threshold

__all__ = ["sequential_solution"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def sequential_solution(
    estimator: Estimator,
    systems: tuple[str, ...],
    table: MeasurementTable,
    *,
    status: npt.NDArray[np.str_],
    reason: npt.NDArray[np.str_],
    p_ecef_m: FloatArray,
    clock_m: FloatArray,
    cov_ecef_m2: FloatArray,
    n_sats: npt.NDArray[np.int64],
    present: BoolArray,
    chi2: FloatArray,
    n_iter: npt.NDArray[np.int64],
    residual_m: FloatArray,
    used: BoolArray,
    el_rad: FloatArray,
    az_rad: FloatArray,
    var_m2: FloatArray,
    use: BoolArray,
    record_reason: npt.NDArray[np.str_] | None,
) -> Solution:
    """The solution of per-epoch arrays (E,) / (E, 3) / (E, K) / (E, 3, 3) and per-record arrays (M,);
    ``present`` (E, K) the clock columns each epoch estimated, ``use`` (M,) the records with a variance."""
    ep = table.epoch_index
    n_ep = table.n_epochs
    ok = status == EpochStatus.OK.value
    dops = np.full((n_ep, 4), np.nan)
    if np.any(used):
        dops = batched_dops(el_rad[used], az_rad[used], ep[used], n_ep)
    dof = n_sats - 3 - present.sum(axis=1)
    return Solution(
        estimator=estimator,
        systems=systems,
        week=table.week.copy(),
        tow_s=table.tow_s.copy(),
        status=status,
        reason=reason,
        p_ecef_m=np.where(ok[:, None], p_ecef_m, np.nan),
        clock_m=np.where(ok[:, None], clock_m, np.nan),
        cov_ecef_m2=np.where(ok[:, None, None], cov_ecef_m2, np.nan),
        n_sats=np.where(ok, n_sats, 0),
        dops=dops,
        chi2=chi2,
        chi2_threshold=chi2_threshold(dof),
        n_iter=n_iter,
        residual_m=residual_m,
        used=used & ok[ep],
        el_rad=el_rad,
        az_rad=az_rad,
        var_m2=np.where(use, var_m2, np.nan),
        record_reason=record_reason,
    )
