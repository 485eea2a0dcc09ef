"""``skyfactor report DIR [DIR ...]``: comparison tables across result folders of ``skyfactor run``, or the
report of a sweep folder of ``skyfactor sweep`` (rebuilt from its cells: ``summary.csv``, ``report.md``,
figures)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the ``report`` options."""
    p.add_argument(
        "dirs",
        metavar="DIR",
        nargs="+",
        help="result folders (each with a metrics.json) or sweep folders (with a sweep.json)",
    )
    p.add_argument("-o", "--out", metavar="FILE.md", help="also write the tables to this markdown file")


def run(args: argparse.Namespace) -> int:
    """Read the folders, print the markdown tables (and write them to ``--out``, atomically).

    A sweep folder's report is rebuilt and written into it (``report.md``, ``summary.csv``, ``figures/``) and
    printed; the result folders among ``DIR`` get the comparison tables. ``--out`` must not be one of the
    folders' ``metrics.json`` files or a sweep's own files (refused before anything is written).
    """
    from ..results.folder import read_result_folder
    from ..results.outputs import atomic_write_text, check_output_file, refuse_clobbering, require_inputs
    from ..results.tables import comparison_tables
    from ..sweep.report import is_sweep_folder, write_sweep_report

    require_inputs([(d, "a result folder of 'skyfactor run'") for d in args.dirs], folder=True)
    sweeps = [d for d in args.dirs if is_sweep_folder(d)]
    plain = [d for d in args.dirs if not is_sweep_folder(d)]
    if args.out is not None:
        check_output_file(args.out, "-o")
        protected = [Path(d) / "metrics.json" for d in plain]
        protected += [Path(d) / name for d in sweeps for name in ("sweep.json", "summary.csv", "report.md")]
        refuse_clobbering([("-o", args.out)], protected)
    folders = [read_result_folder(d) for d in plain]
    parts = [write_sweep_report(d).report_md for d in sweeps]
    if folders:
        parts.append(comparison_tables(folders))
    text = "\n".join(parts)
    sys.stdout.write(text)
    if args.out is not None:
        atomic_write_text(args.out, text)
    return 0
