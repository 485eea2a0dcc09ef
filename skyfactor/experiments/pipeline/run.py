"""``run_dataset``: the stages of the batch pipeline under ``skyfactor run``, chained.

::

    load_inputs       RINEX -> MeasurementTable; truth and signal truth matched to epochs / records
    reference         plain WLS: the position each epoch's satellite directions are computed from
    run_perception    per record: class, confidence, reason, reflection delay and its sigma
    solve_method      per method: WLS / graph / window with the perception's exclusions, corrections, noise
    evaluate          metrics.json sections
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from ...estimation.inputs import filled_positions
from ...estimation.solution import Estimator
from ...estimation.wls import WlsSettings
from .estimation import solve_method, window_settings
from .evaluation import evaluate
from .perception import run_perception
from .reference import load_inputs, reference_solution
from .settings import USES_LIDAR, PipelineSettings
from .types import MethodResult, RunResult

if TYPE_CHECKING:
    from ..datasets import DatasetConfig

__all__ = ["run_dataset"]


def _method_bar(methods: Sequence[Estimator], enabled: bool) -> Any:
    if not enabled or len(methods) < 2:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=len(methods), desc="estimation", unit="method", file=sys.stderr, leave=False)


def run_dataset(config: DatasetConfig, settings: PipelineSettings = PipelineSettings()) -> RunResult:
    """Run every method of ``settings`` on the recording of ``config`` and evaluate them against its truth."""
    t0 = time.perf_counter()
    ws = settings.wls if settings.wls is not None else WlsSettings(systems=tuple(config.systems))
    inputs = load_inputs(config, ws)
    warnings = list(inputs.warnings)
    table, nav = inputs.table, inputs.nav
    t_load = time.perf_counter() - t0

    t1 = time.perf_counter()
    reference = reference_solution(inputs, ws)
    t_ref = time.perf_counter() - t1
    t2 = time.perf_counter()
    need_lidar = any(m in USES_LIDAR for m in settings.methods)
    perception, samples = run_perception(
        table, filled_positions(reference), config, ws, settings, need_lidar=need_lidar
    )
    t_perc = time.perf_counter() - t2
    warnings += list(perception.notes)

    if Estimator.WINDOW in settings.methods:  # the folder's config.json records what the window ran with
        settings = replace(settings, window=window_settings(settings, ws))
    ins = None
    if Estimator.INS in settings.methods:  # the bag's raw IMU, read once
        from .ins import ins_input

        ins = ins_input(config)
        warnings += list(ins.imu.notes) + ([f"ins: {ins.imu.problem}"] if ins.imu.problem else [])
    results: dict[str, MethodResult] = {}
    est_time: dict[str, float] = {}
    bar = _method_bar(settings.methods, settings.progress and table.n_epochs >= 50)
    for method in settings.methods:
        if bar is not None:
            bar.set_postfix_str(method.value)
        t3 = time.perf_counter()
        if method is Estimator.INS:
            from .ins import solve_ins_method

            sol, why, note = solve_ins_method(table, nav, ws, perception, settings, ins)
        else:
            sol, why, note = solve_method(method, table, nav, ws, perception, reference, settings)
        dt = time.perf_counter() - t3 + (t_ref if method is Estimator.WLS else 0.0)
        results[method.value] = MethodResult(method, sol, not why, why, dt, note)
        est_time[method.value] = dt
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    timing: dict[str, Any] = {"load": t_load, "perception": t_perc, "estimation": est_time}
    metrics, errors = evaluate(
        config, table, results, perception, inputs.truth_ecef_m, inputs.has_truth, inputs.signal_class,
        inputs.signal_nlos_excess_m, timing,
    )  # fmt: skip
    return RunResult(
        config=config,
        settings=settings,
        wls_settings=ws,
        table=table,
        nav=nav,
        perception=perception,
        results=results,
        truth_ecef_m=inputs.truth_ecef_m,
        has_truth=inputs.has_truth,
        signal_class=inputs.signal_class,
        signal_nlos_excess_m=inputs.signal_nlos_excess_m,
        errors_enu_m=errors,
        metrics=metrics,
        sky_samples=samples,
        timing_s=timing,
        warnings=tuple(warnings),
    )
