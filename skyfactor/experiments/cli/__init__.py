"""The ``skyfactor`` command line: a thin layer that only parses, loads, calls library functions and saves.

Each sub-command lives in its own module (:data:`COMMAND_MODULES`, ``skyfactor.experiments.cli.<name>``)
exposing ``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only when their command
runs, so ``skyfactor --help`` starts fast. The work itself is in the API modules the commands call.

Exit codes and how errors are reported, the same for every command: :mod:`.exits`.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
from collections.abc import Sequence

from ... import __version__
from .exits import (
    EXIT_BAD_INPUT,
    EXIT_CODES,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    EXIT_USAGE,
    internal_error,
    on_sigterm,
    run_command,
)

__all__ = [
    "COMMANDS",
    "COMMAND_MODULES",
    "EXIT_BAD_INPUT",
    "EXIT_CODES",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_TERMINATED",
    "EXIT_USAGE",
    "main",
]

COMMANDS: dict[str, str] = {
    "spp": "single-point positioning from RINEX (WLS or per-epoch factor graph)",
    "simulate": "build a synthetic urban-canyon recording (RINEX + ROS bag + truth)",
    "run": "run estimators on a dataset.toml and write a result folder",
    "demo": "the main job on the built-in default: simulate both canyons, run every method",
    "report": "comparison tables across result folders",
    "sky-mask": "sky masks (PNG, 255 = sky) from fish-eye images",
    "visibility": "LOS/NLOS class and confidence per satellite and epoch",
    "bag2rinex": "RINEX 3.04 observations from the u-blox raw measurements (RxmRAWX) of a ROS bag",
    "sweep": "recordings x methods x settings on a process pool or Dask, one report",
}
"""Sub-command name -> one-line help."""

COMMAND_MODULES: dict[str, str] = {
    "spp": "skyfactor.experiments.cli.spp",
    "simulate": "skyfactor.experiments.cli.simulate",
    "run": "skyfactor.experiments.cli.run",
    "demo": "skyfactor.experiments.cli.demo",
    "report": "skyfactor.experiments.cli.report",
    "sky-mask": "skyfactor.experiments.cli.sky_mask",
    "visibility": "skyfactor.experiments.cli.visibility",
    "bag2rinex": "skyfactor.experiments.cli.bag2rinex",
    "sweep": "skyfactor.experiments.cli.sweep",
}
"""Sub-command name -> the module holding its ``add_arguments`` and ``run``."""


_DEBUG_HELP = "on an internal error, print the traceback (also: SKYFACTOR_DEBUG=1)"


def _module_for(name: str) -> str:
    return COMMAND_MODULES[name]


def _build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skyfactor",
        description="GNSS positioning in urban canyons with sky cameras, LiDAR and factor graphs.",
    )
    parser.add_argument("--version", action="version", version=f"skyfactor {__version__}")
    parser.add_argument("--debug", action="store_true", help=_DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    # Only the chosen command's module is imported; the others get a placeholder parser for --help.
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=_DEBUG_HELP)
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
    """Entry point of the ``skyfactor`` console script; returns the process exit code (module docstring).

    Usage errors end in ``SystemExit(2)`` from ``argparse`` (and ``--help`` in ``SystemExit(0)``).
    """
    args_list = list(sys.argv[1:] if argv is None else argv)
    if argv is None and threading.current_thread() is threading.main_thread():  # the console script
        signal.signal(signal.SIGTERM, on_sigterm)
    try:  # importing the command's module (numpy, ...) can fail or be interrupted too
        parser = _build_parser(args_list)
    except KeyboardInterrupt:
        print("skyfactor: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        return internal_error("skyfactor", exc, argparse.Namespace(debug="--debug" in args_list))
    args = parser.parse_args(args_list)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    cmd = f"skyfactor {args.command}"
    if getattr(args, "_missing", None):
        print(
            f"{cmd}: not available in this build (module {_module_for(args.command)} missing)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    return run_command(cmd, args._run, args)


if __name__ == "__main__":
    raise SystemExit(main())
