"""Single-point positioning from RINEX files: the typed API under ``skyfactor spp``."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConfigError, InputFileError
from ..estimation.solution import EpochStatus, Estimator, Solution
from ..estimation.wls import WlsSettings, solve_wls
from ..gnss.epoch import MeasurementTable, build_measurements
from ..gnss.rinex_nav import NavData, read_nav
from ..gnss.rinex_obs import ObsData, read_obs

if TYPE_CHECKING:
    from ..estimation.ins import ImuData

__all__ = ["ESTIMATORS", "ESTIMATOR_OPTIONS", "SppResult", "load_rinex", "run_spp", "summary_line"]

ESTIMATOR_OPTIONS: dict[str, Estimator] = {
    "wls": Estimator.WLS,
    "graph": Estimator.FG,
    "window": Estimator.WINDOW,
    "ins": Estimator.INS,
}
"""The estimators of ``skyfactor spp --estimator`` by their option names (``graph``: the per-epoch graph)."""
ESTIMATORS: tuple[Estimator, ...] = tuple(ESTIMATOR_OPTIONS.values())
"""Estimators :func:`run_spp` accepts."""


@dataclass(frozen=True)
class SppResult:
    """What :func:`run_spp` produced: the solution, its inputs and timings."""

    solution: Solution
    table: MeasurementTable
    obs: ObsData
    nav: NavData
    settings: WlsSettings
    timing_s: dict[str, float] = field(default_factory=dict)
    """Wall time of each stage [s]: ``load`` (files read, measurement table built) and ``solve``."""


def load_rinex(
    obs_path: str | Path,
    nav_paths: Sequence[str | Path],
    systems: Sequence[str],
    max_prn: dict[str, int] | None = None,
) -> tuple[ObsData, NavData, MeasurementTable]:
    """Read observations and navigation data and assemble the measurement table (``max_prn``: see
    :func:`skyfactor.gnss.epoch.build_measurements`).

    Unreadable observation epochs travel with the table (``table.unreadable``) so outputs can list them.

    Raises:
        InputFileError: the observation file has no observation epoch that could be read.
    """
    obs = read_obs(obs_path)
    if obs.n_epochs == 0:
        if not obs.unreadable:
            raise InputFileError(obs_path, "no observation epochs")
        first = obs.unreadable[0]
        raise InputFileError(
            obs_path,
            f"no readable observation epochs ({len(obs.unreadable)} unreadable, the first: {first.reason})",
            first.line,
        )
    nav = read_nav(list(nav_paths))
    table = build_measurements(obs, nav, systems=tuple(systems), max_prn=max_prn)
    return obs, nav, table


def run_spp(
    obs_path: str | Path,
    nav_paths: Sequence[str | Path],
    settings: WlsSettings = WlsSettings(),
    estimator: Estimator = Estimator.WLS,
    max_prn: dict[str, int] | None = None,
    imu: ImuData | None = None,
    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> SppResult:
    """Solve every epoch of a RINEX observation file with ``estimator`` (one of :data:`ESTIMATORS`).

    ``window`` is the sliding-window smoother with its own defaults (robust kernel, Doppler, motion model); the
    WLS settings given here (systems, masks, weighting) are passed on to it. ``ins`` (the GNSS/INS window)
    needs ``imu``, the IMU samples, and the antenna's ``lever_arm_m`` in the IMU frame [m].
    """
    if estimator == Estimator.INS and imu is None:
        raise ConfigError("run_spp: the ins estimator needs IMU samples (skyfactor spp --imu BAG)")
    if estimator not in ESTIMATORS:
        choices = ", ".join(e.value for e in ESTIMATORS)
        raise ConfigError(f"run_spp: unknown estimator '{estimator}'; choose one of {choices}")
    t0 = time.perf_counter()
    obs, nav, table = load_rinex(obs_path, nav_paths, settings.systems, max_prn=max_prn)
    t2 = time.perf_counter()
    if estimator == Estimator.WLS:
        sol = solve_wls(table, nav.iono_gps, settings, iono_bds=nav.iono_bds)
    elif estimator == Estimator.FG:
        from ..estimation.graph import GraphSettings, solve_graph

        sol = solve_graph(table, nav.iono_gps, GraphSettings(wls=settings), iono_bds=nav.iono_bds)
    elif estimator == Estimator.INS:
        from ..estimation.ins import InsSettings, solve_ins

        assert imu is not None
        ins_settings = InsSettings(wls=settings, lever_arm_m=lever_arm_m)
        sol = solve_ins(table, nav.iono_gps, imu, ins_settings, iono_bds=nav.iono_bds)
    else:
        from ..estimation.window import WindowSettings, solve_window

        sol = solve_window(table, nav.iono_gps, WindowSettings(wls=settings), iono_bds=nav.iono_bds)
    t3 = time.perf_counter()
    timing = {"load": t2 - t0, "solve": t3 - t2}
    return SppResult(solution=sol, table=table, obs=obs, nav=nav, settings=settings, timing_s=timing)


def summary_line(sol: Solution, table: MeasurementTable | None = None) -> str:
    """One line: epochs solved out of all input epochs and the statuses of the others.

    With ``table``, its unreadable input epochs count as input epochs with status ``unreadable``.
    """
    n_unreadable = 0 if table is None else len(table.unreadable)
    statuses, counts = np.unique(sol.status, return_counts=True)
    tally = dict(zip(statuses.tolist(), counts.tolist(), strict=True))
    if n_unreadable:
        tally[EpochStatus.UNREADABLE.value] = tally.get(EpochStatus.UNREADABLE.value, 0) + n_unreadable
    others = ", ".join(f"{c} {s}" for s, c in sorted(tally.items()) if s != "ok")
    n_ok = int(sol.ok.sum())
    return f"{n_ok}/{sol.n_epochs + n_unreadable} epochs solved" + (f" ({others})" if others else "")
