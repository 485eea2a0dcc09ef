"""``skyfactor spp``: single-point positioning from RINEX, RTKLIB-format ``.pos`` and an every-epoch CSV."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .args import float_in, max_prn_item, systems_list

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the ``spp`` options (see ARCHITECTURE.md, CLI contract)."""
    p.add_argument("obs", metavar="OBS", help="RINEX observation file (2.10-3.05, optionally gzip)")
    p.add_argument("nav", metavar="NAV", nargs="+", help="RINEX navigation file(s)")
    p.add_argument("-o", "--out", dest="out", required=True, metavar="OUT.pos", help="solution file to write")
    p.add_argument(
        "--ecef", action="store_true", help="ECEF x/y/z columns instead of latitude/longitude/height"
    )
    p.add_argument(
        "--systems",
        type=systems_list,
        default="G,C,E",
        help="constellations to use, e.g. G,C,E (default: %(default)s)",
    )
    p.add_argument(
        "--elev-mask-deg",
        type=float_in(-90.0, 90.0, "deg"),
        default=15.0,
        help="elevation mask [deg], -90..90 (default: 15)",
    )
    p.add_argument(
        "--cn0-mask-dbhz",
        type=float_in(0.0, 100.0, "dB-Hz"),
        default=0.0,
        help="C/N0 mask [dB-Hz], 0..100 (default: off)",
    )
    p.add_argument(
        "--weighting",
        choices=("rtklib", "cn0-elevation"),
        default="rtklib",
        help="measurement variance model",
    )
    p.add_argument(
        "--estimator",
        choices=("wls", "graph", "window", "ins"),
        default="wls",
        help="estimator (default: wls)",
    )
    p.add_argument(
        "--imu", metavar="BAG", help="ROS bag with the raw IMU (sensor_msgs/Imu) for --estimator ins"
    )
    p.add_argument("--imu-topic", default="/imu/data", help="IMU topic of --imu (default: /imu/data)")
    p.add_argument(
        "--lever-arm-m",
        type=lambda s: tuple(float(x) for x in s.split(",")),
        default=(0.0, 0.0, 0.0),
        metavar="X,Y,Z",
        help="antenna in the IMU frame (x right, y forward, z up) [m] for --estimator ins (default: 0,0,0)",
    )
    p.add_argument("--iono", choices=("klobuchar-gps", "klobuchar-own", "off"), default="klobuchar-gps")
    p.add_argument("--tropo", choices=("saastamoinen", "off"), default="saastamoinen")
    p.add_argument(
        "--max-prn",
        type=max_prn_item,
        action="append",
        default=[],
        metavar="SYS=N",
        help="highest PRN used per system (default RTKLIB's: G=32 R=27 E=36 C=50 J=10); e.g. C=63 adds C59-C62",
    )
    p.add_argument("--chi2-reject", action="store_true", help="reject epochs failing the chi-square test")
    p.add_argument(
        "--csv", metavar="OUT.csv", help="also write every epoch, solved or not, as CSV (not an input file)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no summary on stderr")


def run(args: argparse.Namespace) -> int:
    """Check the paths, load, solve, write; returns 0 when at least one epoch was solved, 1 otherwise.

    Nothing is written when an input is missing or an output is unwritable, is an input, or is given twice.
    """
    from ...estimation.records import AtmosphereSettings
    from ...estimation.wls import WlsSettings
    from ...gnss.constellation import parse_systems
    from ...gnss.weighting import weighting_from_name
    from ..results.outputs import check_output_file, refuse_clobbering, require_inputs
    from ..results.solution_io import write_pos, write_solution_csv
    from ..spp import ESTIMATOR_OPTIONS, run_spp, summary_line

    require_inputs(
        [(args.obs, "the RINEX observation file"), *[(n, "a RINEX navigation file") for n in args.nav]]
    )
    outputs = [("-o", args.out), *([("--csv", args.csv)] if args.csv is not None else [])]
    for opt, path in outputs:
        check_output_file(path, opt)
    refuse_clobbering(outputs, [args.obs, *args.nav])
    systems = tuple(c.value for c in parse_systems(args.systems))
    max_prn: dict[str, int] = dict(args.max_prn)
    settings = WlsSettings(
        systems=systems,
        elev_mask_rad=float(np.deg2rad(args.elev_mask_deg)),
        cn0_mask_dbhz=args.cn0_mask_dbhz,
        weighting=weighting_from_name(args.weighting),
        atmosphere=AtmosphereSettings(iono=args.iono, tropo=args.tropo),
        chi2_reject=args.chi2_reject,
    )
    imu = None
    if args.estimator == "ins":
        from ...errors import ConfigError, InputFileError
        from ..datasets.imu import read_imu_bag

        if args.imu is None:
            raise ConfigError("--estimator ins needs the IMU: --imu BAG (a ROS bag with sensor_msgs/Imu)")
        if len(args.lever_arm_m) != 3:
            raise ConfigError(f"--lever-arm-m must be X,Y,Z in metres, got {args.lever_arm_m}")
        from pathlib import Path

        got = read_imu_bag(Path(args.imu), args.imu_topic)
        if got.data is None:
            raise InputFileError(args.imu, got.problem.removeprefix(f"{args.imu}: "))
        imu = got.data
    result = run_spp(
        args.obs, args.nav, settings, estimator=ESTIMATOR_OPTIONS[args.estimator], max_prn=max_prn,
        imu=imu, lever_arm_m=args.lever_arm_m,
    )  # fmt: skip
    header = [
        "program   : skyfactor spp",
        f"inp file  : {args.obs}",
        *[f"inp file  : {n}" for n in args.nav],
        f"estimator : {args.estimator}",
        f"pos mode  : single, systems {','.join(systems)}",
        f"elev mask : {args.elev_mask_deg:.1f} deg",
        f"ionos opt : {args.iono}",
        f"tropo opt : {args.tropo}",
        f"weighting : {args.weighting}",
        f"chi2 rej. : {'on' if args.chi2_reject else 'off'}",
    ]
    write_pos(args.out, result.solution, ecef=args.ecef, header_lines=header)
    if args.csv is not None:
        write_solution_csv(args.csv, result.solution, result.table)
    if not args.quiet:
        for w in (*result.obs.warnings, *result.nav.warnings):
            print(f"warning: {w}", file=sys.stderr)
        print(f"skyfactor spp: {summary_line(result.solution, result.table)} -> {args.out}", file=sys.stderr)
    return 0 if bool(result.solution.ok.any()) else 1
