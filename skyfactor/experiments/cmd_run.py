"""``skyfactor run DATASET.toml --out DIR [--methods m1,m2,...]``: every estimator on one recording."""

from __future__ import annotations

import argparse
import sys

import numpy as np

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the ``run`` options (see ARCHITECTURE.md, CLI contract)."""
    p.add_argument("dataset", metavar="DATASET.toml", help="dataset file (paths inside relative to it)")
    p.add_argument("--out", required=True, metavar="DIR", help="result folder to write (created if needed)")
    p.add_argument(
        "--methods",
        default=None,
        help="comma-separated methods (default: wls,wls-ne,wls-nc,fg,fg-nc,fg-huber,fg-dcs,wls-fde; 'all' adds window)",
    )
    p.add_argument("--systems", default=None, help="override the dataset's constellations, e.g. G,C")
    p.add_argument("--elev-mask-deg", type=float, default=15.0, help="elevation mask [deg] (default: 15)")
    p.add_argument(
        "--visibility", choices=("default", "paper"), default="default", help="LOS/NLOS rule of the camera"
    )
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")


def run(args: argparse.Namespace) -> int:
    """Load, run, write the result folder, print the summary; 0 when some method solved an epoch."""
    from ..errors import ConfigError
    from ..estimation.wls import WlsSettings
    from ..gnss.constellation import parse_systems
    from .dataset import load_dataset
    from .pipeline import DEFAULT_METHODS, PipelineSettings, parse_methods, run_dataset
    from .results import summary_text, write_result_folder

    config = load_dataset(args.dataset)
    systems = config.systems
    if args.systems:
        try:
            systems = tuple(c.value for c in parse_systems(args.systems))
        except ValueError as exc:
            raise ConfigError(f"--systems: {exc}") from None
    methods = DEFAULT_METHODS if args.methods is None else parse_methods(args.methods)
    settings = PipelineSettings(
        methods=methods,
        wls=WlsSettings(systems=tuple(systems), elev_mask_rad=float(np.deg2rad(args.elev_mask_deg))),
        visibility_method=args.visibility,
        progress=not args.quiet,
    )
    result = run_dataset(config, settings)
    write_result_folder(result, args.out, plots=not args.no_plots)
    if not args.quiet:
        for w in result.warnings:
            print(f"warning: {w}", file=sys.stderr)
        print(summary_text(result, args.out), file=sys.stderr)
    solved = any(bool(r.solution.ok.any()) for r in result.results.values())
    return 0 if solved else 1
