"""The evaluation stage: the ``metrics.json`` document of a run (:mod:`skyfactor.experiments.results.metrics`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ...perception.classes import Visibility
from ..results import metrics as mx
from .types import MethodResult, Perception

if TYPE_CHECKING:
    from ...gnss.epoch import MeasurementTable
    from ..datasets import DatasetConfig

__all__ = ["evaluate", "predicted_classes", "satellite_counts"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


def _eval_epochs(has_truth: BoolArray) -> BoolArray:
    return has_truth if np.any(has_truth) else np.ones_like(has_truth)


def predicted_classes(perception: Perception) -> IntArray:
    """(M,) the camera's call as :func:`~skyfactor.experiments.results.metrics.visibility_metrics` scores it:
    1 NLOS, 0 LOS (FOLIAGE too: a direct, attenuated signal), -1 undecided (every record -1 when the camera
    classified no epoch)."""
    cls = perception.cls
    direct = (cls == Visibility.LOS) | (cls == Visibility.FOLIAGE)
    pred = np.where(cls == Visibility.NLOS, 1, np.where(direct, 0, -1)).astype(np.int64)
    if not perception.camera:
        pred[:] = -1
    return pred


def satellite_counts(
    table: MeasurementTable, perception: Perception, signal_class: npt.NDArray[np.str_] | None
) -> tuple[IntArray, IntArray | None, IntArray | None, str]:
    """Per-epoch counts (all, LOS, NLOS) of in-view satellites and the source of the classes.

    The classes are the camera's when it classified, else the signal truth's, else None (``'none'``).
    """
    e = table.n_epochs
    ep = table.epoch_index
    iv = perception.in_view
    n_all = np.bincount(ep[iv], minlength=e)
    if perception.camera:
        los = iv & (perception.cls == Visibility.LOS)
        nlos = iv & (perception.cls == Visibility.NLOS)
        src = "camera"
    elif signal_class is not None:
        los, nlos, src = iv & (signal_class == "los"), iv & (signal_class == "nlos"), "signal truth"
    else:
        return n_all, None, None, "none"
    return n_all, np.bincount(ep[los], minlength=e), np.bincount(ep[nlos], minlength=e), src


def evaluate(
    config: DatasetConfig,
    table: MeasurementTable,
    results: dict[str, MethodResult],
    perception: Perception,
    truth_ecef_m: FloatArray,
    has_truth: BoolArray,
    signal_class: npt.NDArray[np.str_] | None,
    signal_nlos_excess_m: FloatArray | None,
    timing_s: dict[str, Any],
) -> tuple[dict[str, Any], dict[str, FloatArray]]:
    """The ``metrics.json`` document and each method's ENU errors ``(E, 3)``."""
    errors: dict[str, FloatArray] = {}
    methods: dict[str, Any] = {}
    for name, r in results.items():
        err = mx.enu_errors(r.solution.p_ecef_m, truth_ecef_m)
        errors[name] = err
        entry = mx.positioning_metrics(err, has_truth, r.solution.ok)
        cov_enu = mx.enu_covariances(r.solution.cov_ecef_m2, r.solution.p_ecef_m)
        entry |= mx.consistency_metrics(err, cov_enu, has_truth, r.solution.ok)
        if not r.applicable:
            entry = {k: None for k in entry} | {
                "epochs_solved": 0,
                "status": "not_applicable",
                "reason": r.reason,
            }
        elif r.note:
            entry["note"] = r.note
        methods[name] = entry
    doc: dict[str, Any] = {
        "dataset": config.name,
        "epochs": int(_eval_epochs(has_truth).sum()),
        "methods": methods,
    }
    if signal_class is not None and signal_nlos_excess_m is not None:
        iv = perception.in_view
        doc["visibility"] = mx.visibility_metrics(predicted_classes(perception)[iv], signal_class[iv])
        nlos = perception.cls == Visibility.NLOS
        corr = iv & nlos & (signal_class == "nlos") & np.isfinite(perception.reflection_delay_m)
        doc["nlos_correction"] = mx.nlos_correction_metrics(
            perception.reflection_delay_m[corr], signal_nlos_excess_m[corr]
        )
    n_all, n_los, n_nlos, _src = satellite_counts(table, perception, signal_class)
    sel = _eval_epochs(has_truth)
    doc["satellites"] = mx.satellite_metrics(
        None if n_los is None else n_los[sel], None if n_nlos is None else n_nlos[sel], n_all[sel]
    )
    doc["timing_s"] = timing_s
    return doc, errors
