"""``skyfactor visibility DATASET.toml --out FILE.csv``: LOS / NLOS / unknown per satellite and epoch.

Loads, calls :func:`skyfactor.experiments.pipeline.perceive_dataset`, writes the CSV of
:mod:`skyfactor.experiments.results.visibility_csv` and prints a summary to stdout: epochs, records, LOS /
NLOS / unknown counts with the reasons, the LOS / NLOS accuracy against the simulator's signal truth when the
dataset has one (``[truth] signals``), and timings.

Exit codes (the convention of every command, :mod:`skyfactor.experiments.cli`): 0 when the camera classified
at least one epoch; 1 when it classified none (the CSV is still written, every row with its reason), and for
bad input (a missing or invalid dataset file, RINEX file or bag, a dataset without ``[sensors]`` or
``[camera]``, a bag without the image or IMU topic, an output that cannot be written or is an input), no CSV
written then; 2 for a bad option (usage error).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .args import float_in, systems_list

if TYPE_CHECKING:
    from ..pipeline.visibility import VisibilityResult

__all__ = ["add_arguments", "run", "summary_text"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the ``visibility`` options (see ARCHITECTURE.md, CLI contract)."""
    p.description = (
        "LOS / NLOS / unknown class and confidence per satellite and epoch from the sky camera (the "
        "perception step of 'skyfactor run' alone). FILE.csv: one row per measurement record and epoch, "
        "columns week,tow,sat,class,confidence,el_deg,az_deg,pixel_x,pixel_y,reason (reason empty when "
        "decided, else why not), plus delay_m,delay_sigma_m when the LiDAR is used. Exit 0 when the camera "
        "classified some epoch, 1 when none or for bad input, 2 for a bad option."
    )
    p.add_argument("dataset", metavar="DATASET.toml", help="dataset file with [sensors] and [camera]")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="CSV to write (folders created)")
    p.add_argument(
        "--systems", type=systems_list, default=None, help="override the dataset's constellations, e.g. G,C"
    )
    p.add_argument(
        "--elev-mask-deg",
        type=float_in(-90.0, 90.0, "deg"),
        default=15.0,
        help="elevation mask [deg], -90..90 (default: 15)",
    )
    p.add_argument(
        "--method",
        choices=("default", "paper"),
        default="default",
        help="visibility rule: 'default' (side of the sky boundary) or 'paper' (Algorithm 1 of Bai et al.)",
    )
    lidar = p.add_mutually_exclusive_group()
    lidar.add_argument(
        "--lidar",
        dest="lidar",
        action="store_true",
        default=None,
        help="estimate NLOS reflection delays from the LiDAR and write delay_m,delay_sigma_m "
        "(default: on when the bag has the scan topic)",
    )
    lidar.add_argument("--no-lidar", dest="lidar", action="store_false", help="camera only")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, warnings or summary")


def run(args: argparse.Namespace) -> int:
    """Check the paths, perceive, write the CSV, print the summary (exit codes: see the module docstring)."""
    from ..datasets import load_dataset
    from ..pipeline.visibility import perceive_dataset
    from ..results.outputs import check_output_file, dataset_inputs, refuse_clobbering, require_inputs
    from ..results.visibility_csv import write_visibility_csv

    require_inputs([(args.dataset, "the dataset file")])
    check_output_file(args.out, "--out")
    config = load_dataset(args.dataset)
    refuse_clobbering([("--out", args.out)], dataset_inputs(config))
    result = perceive_dataset(
        config, systems=args.systems, elev_mask_deg=args.elev_mask_deg, method=args.method, lidar=args.lidar,
        progress=not args.quiet,
    )  # fmt: skip
    t0 = time.perf_counter()
    write_visibility_csv(args.out, result)
    result.timing_s["write"] = time.perf_counter() - t0
    if not args.quiet:
        for w in result.warnings:
            print(f"warning: {w}", file=sys.stderr)
        print(summary_text(result, args.out))
    elif not result.perception.camera:  # a non-zero exit always says why, even with -q
        print(
            f"{config.source}: the camera classified no epoch: {result.perception.camera_reason}",
            file=sys.stderr,
        )
    return 0 if result.perception.camera else 1


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100.0 * x:.1f}%"


def summary_text(result: VisibilityResult, out: str | Path) -> str:
    """A few lines: epochs, records, class counts with the reasons, accuracy against truth, timings."""
    from ...perception.classes import Visibility

    t, p, ws = result.table, result.perception, result.wls_settings
    counts = result.class_counts
    n_img = sum(s == "ok" for s in p.image_status)
    n_hdg = sum(s == "ok" for s in p.heading_status)
    n_cls = int(
        np.count_nonzero(np.bincount(t.epoch_index[p.cls != Visibility.UNKNOWN], minlength=t.n_epochs))
    )
    lines = [
        f"skyfactor visibility: {result.config.name}: {t.n_epochs} epochs, {int(t.sat.shape[0])} records "
        f"(systems {','.join(ws.systems)}, elevation mask {np.rad2deg(ws.elev_mask_rad):g} deg, method "
        f"{result.method.value}, LiDAR {'on' if result.lidar else 'off'}) -> {out}",
        f"  epochs with an image {n_img}/{t.n_epochs}, with a heading {n_hdg}/{t.n_epochs}, classified by "
        f"the camera {n_cls}/{t.n_epochs}; reference WLS solved {int(result.reference_ok.sum())}/{t.n_epochs}",
        f"  LOS {counts[Visibility.LOS]}, NLOS {counts[Visibility.NLOS]}, foliage {counts[Visibility.FOLIAGE]}, "
        f"unknown {counts[Visibility.UNKNOWN]}",
    ]
    kinds, kc = np.unique(p.reason[p.reason != ""], return_counts=True)
    if kinds.size:
        order = np.argsort(-kc, kind="stable")
        lines.append("  unknown: " + ", ".join(f"{kinds[j]} {kc[j]}" for j in order))
    if result.lidar:
        lines.append(
            f"  NLOS with a reflection delay: {int(np.isfinite(p.reflection_delay_m).sum())}/{counts[Visibility.NLOS]}"
        )
    vm = result.metrics
    if vm is not None:
        lines.append(
            f"  accuracy vs signal truth (in-view records the camera decided): LOS {_pct(vm['los_accuracy'])} "
            f"of {vm['los_total']}, NLOS {_pct(vm['nlos_accuracy'])} of {vm['nlos_total']}"
        )
    lines.append("  timing: " + ", ".join(f"{k} {v:.2f} s" for k, v in result.timing_s.items()))
    return "\n".join(lines)
