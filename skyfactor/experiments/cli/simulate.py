"""``skyfactor simulate SCENE --out DIR [--epochs N] [--seed S] [--error-budget]``: write a synthetic
recording."""

from __future__ import annotations

import argparse
from pathlib import Path

from .args import MAX_EPOCHS, MAX_SEED, int_in

__all__ = ["RECORDING_PATTERNS", "add_arguments", "format_error_budget", "run"]

RECORDING_PATTERNS = ("*.rnx", "*.toml", "*.bag", "truth/*.csv", "sensors/*")
"""``fnmatch`` patterns of what the simulator writes into a recording folder."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skyfactor simulate``."""
    parser.add_argument(
        "scene", metavar="SCENE", help="a built-in scene name (canyon-regular, ...) or a scene .toml"
    )
    parser.add_argument("--out", "-o", required=True, metavar="DIR", help="recording folder to write")
    parser.add_argument(
        "--epochs",
        type=int_in(1, MAX_EPOCHS),
        default=None,
        help=f"1 Hz GNSS epochs, 1..{MAX_EPOCHS} (default: the scene's)",
    )
    parser.add_argument(
        "--seed",
        type=int_in(0, MAX_SEED),
        default=0,
        help=f"random seed, 0..{MAX_SEED} (same seed, same files)",
    )
    parser.add_argument("--no-sensors", action="store_true", help="GNSS and truth only, no ROS bag")
    parser.add_argument(
        "--error-budget",
        action="store_true",
        help="also print the RMS of each per-signal error term (iono and tropo residuals, ephemeris, "
        "multipath, diffraction, noise, NLOS excess) for all, LOS and NLOS signals",
    )


def run(args: argparse.Namespace) -> int:
    """Load the scene, simulate, write the folder and print a summary.

    The recording is written into a hidden staging folder inside ``--out`` and its files renamed into place
    when all are complete (:func:`skyfactor.experiments.results.outputs.staged_folder`): an interrupted simulation
    leaves the folder as it was. A scene file inside ``--out`` under a name the simulator writes is refused.
    """
    from ..results.outputs import check_output_folder, refuse_inputs_in_folder, require_inputs, staged_folder
    from ..simulation import load_scene, simulate

    out = check_output_folder(args.out, "--out")
    scene_file = Path(args.scene)
    if scene_file.suffix == ".toml" or len(scene_file.parts) > 1:  # a path, not a built-in name
        require_inputs([(scene_file, "the scene file")])
        refuse_inputs_in_folder(out, RECORDING_PATTERNS, [scene_file], "--out")
    scene = load_scene(args.scene)
    with staged_folder(out) as stage:
        res = simulate(scene, stage, epochs=args.epochs, seed=args.seed, sensors=not args.no_sensors)
    s = res.stats
    print(
        f"{scene.name}: {res.epochs} epochs -> {out} ({res.size_bytes / 1e6:.1f} MB, "
        f"{res.timing_s.get('total', 0.0):.1f} s)"
    )
    print(
        f"received {s['received_mean']:.2f}/epoch, LOS {s['los_mean']:.2f}, NLOS {s['nlos_mean']:.2f} "
        f"({100 * s['nlos_fraction']:.1f}% of received), LOS per epoch {s['min_los']:.0f}-{s['max_los']:.0f}"
    )
    if args.error_budget:
        print(format_error_budget(res.budget))
    return 0


def format_error_budget(budget: dict[str, dict[str, float]]) -> str:
    """The ``--error-budget`` table: one row per signal class, the RMS [m] of each term."""
    from ..simulation.gnss_sim import BUDGET_TERMS

    names = (*BUDGET_TERMS, "nlos_excess_m", "iono_resid_fraction")
    lines = ["error budget, RMS over received signals [m]:", "  class  signals  " + "  ".join(names)]
    for label, row in budget.items():
        vals = "  ".join(f"{row[n]:{len(n)}.2f}" for n in names)
        lines.append(f"  {label:5s}  {int(row['count']):7d}  {vals}")
    return "\n".join(lines)
