"""``skyfactor report DIR [DIR ...]``: comparison tables across result folders of ``skyfactor run``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the ``report`` options."""
    p.add_argument("dirs", metavar="DIR", nargs="+", help="result folders (each with a metrics.json)")
    p.add_argument("-o", "--out", metavar="FILE.md", help="also write the tables to this markdown file")


def run(args: argparse.Namespace) -> int:
    """Read the folders, print the markdown tables (and write them to ``--out``)."""
    from ..errors import InputFileError
    from .results import comparison_tables, read_result_folder

    folders = [read_result_folder(d) for d in args.dirs]
    text = comparison_tables(folders)
    sys.stdout.write(text)
    if args.out:
        try:
            Path(args.out).write_text(text, encoding="utf-8")
        except OSError as exc:
            raise InputFileError(args.out, f"cannot write the report ({exc.strerror})") from None
    return 0
