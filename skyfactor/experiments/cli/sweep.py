"""``skyfactor sweep SWEEP.toml --out DIR [--workers N] [--scheduler ADDRESS | --cluster local]``."""

from __future__ import annotations

import argparse
import os
import sys

from .args import int_in

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the ``sweep`` options."""
    p.add_argument("sweep", metavar="SWEEP.toml", help="sweep file: recordings, methods, settings grids")
    p.add_argument("--out", required=True, metavar="DIR", help="sweep folder (a rerun skips finished cells)")
    p.add_argument(
        "--workers",
        type=int_in(1, 1024),
        default=None,
        help="worker processes of the local pool or of --cluster local (default: the CPU count)",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786)")
    where.add_argument("--cluster", choices=("local",), help="run on a Dask LocalCluster started here")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")


def run(args: argparse.Namespace) -> int:
    """Check the sweep file and the folder, connect the engine, run the cells, write the report.

    Returns 0 when every cell finished, 1 when some failed (they are listed in ``DIR/report.md``).
    """
    from ..results.outputs import check_output_folder, refuse_clobbering
    from ..sweep import load_sweep, make_engine, run_sweep

    spec = load_sweep(args.sweep)  # every error in the file before anything runs
    out = check_output_folder(args.out, "--out")
    refuse_clobbering([("--out", out / "sweep.json")], [spec.source])
    workers = args.workers or os.cpu_count() or 1
    engine = make_engine(workers, scheduler=args.scheduler, cluster=args.cluster)
    try:
        result = run_sweep(spec, out, engine, progress=not args.quiet)
    finally:
        engine.close()
    if not args.quiet:
        print(
            f"{spec.name}: {result.total} cells ({result.cached} already done, {len(result.ran)} run, "
            f"{len(result.failed)} failed) on {result.engine} in {result.seconds:.1f} s -> {out}/report.md",
            file=sys.stderr,
        )
        for key, err in list(result.failed.items())[:10]:
            print(f"  failed {key[:12]}: {err}", file=sys.stderr)
    return 0 if not result.failed else 1
