"""Batch sweeps: recordings x methods x settings grids, run on a process pool or Dask, with one report.

:mod:`.spec` parses and checks the sweep file (:func:`load_sweep`); :mod:`.cells` lists the cells, keys them
by content hash and runs one (in a worker); :mod:`.engine` runs them (:func:`run_sweep`, :func:`make_engine`);
:mod:`.bootstrap` is the moving-block bootstrap of the paired comparisons; :mod:`.report` builds
``summary.csv``, ``report.md`` and the CDF figures from the sweep folder.

Sweep folder::

    DIR/sweep.json                    manifest: the sweep's settings, every cell's key and folder
    DIR/recordings/<label>-<key>/     simulated recordings (with their dataset.toml)
    DIR/cells/<rec>__<method>__p<j>-<key>/   one result folder per cell, cell.json marks it finished
    DIR/failed/<key>.json             the error of each failed cell (removed when it later succeeds)
    DIR/summary.csv, DIR/report.md, DIR/figures/cdf_<recording>_p<j>.png
"""

from .bootstrap import PairedComparison, block_length, paired_comparison
from .cells import EstimationCell, SimulationCell, estimation_cells, simulation_cells
from .engine import CONNECT_TIMEOUT_S, DaskEngine, Engine, PoolEngine, SweepRun, make_engine, run_sweep
from .report import SweepReport, is_sweep_folder, sweep_report, write_sweep_report
from .spec import SettingsPoint, SweepSpec, build_settings, load_sweep, setting_names

__all__ = [
    "CONNECT_TIMEOUT_S",
    "DaskEngine",
    "Engine",
    "EstimationCell",
    "PairedComparison",
    "PoolEngine",
    "SettingsPoint",
    "SimulationCell",
    "SweepReport",
    "SweepRun",
    "SweepSpec",
    "block_length",
    "build_settings",
    "estimation_cells",
    "is_sweep_folder",
    "load_sweep",
    "make_engine",
    "paired_comparison",
    "run_sweep",
    "setting_names",
    "simulation_cells",
    "sweep_report",
    "write_sweep_report",
]
