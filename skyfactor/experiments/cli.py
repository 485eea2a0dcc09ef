"""The ``skyfactor`` command line: a thin layer that only parses, loads, calls library functions and saves.

Each sub-command lives in its own module ``skyfactor.experiments.cmd_<name>`` exposing
``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only when their command runs, so
``skyfactor --help`` starts fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import SkyfactorError

__all__ = ["COMMANDS", "main"]

COMMANDS: dict[str, str] = {
    "spp": "single-point positioning from RINEX (WLS or per-epoch factor graph)",
    "simulate": "build a synthetic urban-canyon recording (RINEX + ROS bag + truth)",
    "run": "run estimators on a dataset.toml and write a result folder",
    "demo": "the main job on the built-in default: simulate both canyons, run every method",
    "report": "comparison tables across result folders",
    "sky-mask": "sky masks (PNG, 255 = sky) from fish-eye images",
    "visibility": "LOS/NLOS class and confidence per satellite and epoch",
}
"""Sub-command name -> one-line help. The module is ``cmd_<name with - as _>``."""


def _module_for(name: str) -> str:
    return f"skyfactor.experiments.cmd_{name.replace('-', '_')}"


def _build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skyfactor",
        description="GNSS positioning in urban canyons with sky cameras, LiDAR and factor graphs.",
    )
    parser.add_argument("--version", action="version", version=f"skyfactor {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    # Only the chosen command's module is imported; the others get a placeholder parser for --help.
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            try:
                module = importlib.import_module(_module_for(name))
            except ModuleNotFoundError as exc:
                if exc.name == _module_for(name):
                    p.set_defaults(_missing=name)
                    continue
                raise
            module.add_arguments(p)
            p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``skyfactor`` console script; returns the process exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser = _build_parser(args_list)
    args = parser.parse_args(args_list)
    if args.command is None:
        parser.print_help()
        return 2
    if getattr(args, "_missing", None):
        print(f"skyfactor {args.command}: not available in this build", file=sys.stderr)
        return 2
    try:
        return int(args._run(args))
    except SkyfactorError as exc:
        print(f"skyfactor {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"skyfactor {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
