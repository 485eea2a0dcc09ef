"""``skyfactor bag2rinex BAG --out OBS.rnx [--topic T]``: the u-blox raw measurements of a bag as RINEX 3.04.

One RINEX epoch per ``ublox_msgs/RxmRAWX`` message, the header from the messages (observation codes per system,
GLONASS slots, leap seconds, interval), so RTKLIB and other tools read the same records ``skyfactor run`` reads
from the bag with ``[gnss] source = "bag"`` (:mod:`skyfactor.experiments.datasets.bag_gnss`). Messages that
cannot be used and measurements left out are listed on stderr with the topic and time.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..datasets.ublox_msgs import DEFAULT_RAWX_TOPIC
from .args import systems_list

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the ``bag2rinex`` options."""
    p.add_argument("bag", metavar="BAG", help="ROS1 .bag file or ROS2 bag folder with ublox_msgs/RxmRAWX")
    p.add_argument(
        "--out", "-o", required=True, metavar="OBS.rnx", help="RINEX 3.04 file to write (.gz: gzip)"
    )
    p.add_argument(
        "--topic",
        default=DEFAULT_RAWX_TOPIC,
        help="topic of the RxmRAWX messages (default: the u-blox driver's, %(default)s)",
    )
    p.add_argument(
        "--systems", type=systems_list, default=None, help="constellations to keep, e.g. G,C (default: all)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no warnings or summary on stderr")


def run(args: argparse.Namespace) -> int:
    """Read the topic, write the RINEX file (atomically); 0 when at least one epoch was written, else 1."""
    from ...errors import InputFileError
    from ...gnss.rinex_obs_write import obs_data_bytes
    from ..datasets.bag_gnss import read_rawx
    from ..results.outputs import atomic_write_bytes, check_output_file, refuse_clobbering

    bag = Path(args.bag)
    if not bag.exists():
        raise InputFileError(
            bag, "no such file or folder (the bag: a ROS1 .bag file or a ROS2 bag folder); check the path"
        )
    out = check_output_file(args.out, "--out")
    inputs = sorted(f for f in bag.rglob("*") if f.is_file()) if bag.is_dir() else [bag]
    refuse_clobbering([("--out", out)], inputs)
    systems = None if args.systems is None else [s.strip() for s in args.systems.split(",")]
    result = read_rawx(bag, args.topic, systems=systems)
    data = result.data
    if data.n_epochs == 0:
        first = data.unreadable[0].reason if data.unreadable else "no messages"
        raise InputFileError(bag, f"{args.topic}: no epoch could be read ({first})")
    atomic_write_bytes(out, obs_data_bytes(data, program="skyfactor bag2rinex", compress=out.suffix == ".gz"))
    if not args.quiet:
        for w in data.warnings:
            print(f"warning: {w}", file=sys.stderr)
        per_sys = {s: int((data.sat.astype("<U1") == s).sum()) for s in sorted(data.header.obs_types)}
        counts = ", ".join(f"{s} {n}" for s, n in per_sys.items())
        print(
            f"skyfactor bag2rinex: {data.n_epochs}/{result.n_messages} messages -> epochs, "
            f"{data.sat.shape[0]} satellite records ({counts}), {len(result.dropped)} measurement(s) or "
            f"observable(s) left out, {len(data.unreadable)} message(s) unusable -> {out}",
            file=sys.stderr,
        )
    return 0
