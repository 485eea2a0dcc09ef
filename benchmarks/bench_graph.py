"""Benchmark: per-epoch graph vs WLS on the Hong Kong 2019 recording (exactness, speed, accuracy).

    .venv/bin/python benchmarks/bench_graph.py [--runs 5] [--robust]

Loads once, then times the solve only (medians of ``--runs`` runs, interleaved): WLS, the per-epoch graph
(``fg``, default settings: WLS starts, whose time is included), the graph from previous-solution starts
(``fg/prev``), and with ``--robust`` also ``wls-fde``, ``fg-huber``, ``fg-dcs``. Checks both graphs against WLS
on every epoch with both weighting models (position 1e-6 m, covariance 1e-9 relative) and prints the
horizontal RMS against the truth file. Other jobs may share the cores: the load average, the ratio of graph
to WLS time and the rates from CPU time (``time.process_time``, medians) are printed beside the rates.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from skyfactor.estimation.graph import GraphSettings, GraphStart, RobustKernel, solve_graph
from skyfactor.estimation.raim import FdeSettings, solve_wls_fde
from skyfactor.estimation.solution import Solution
from skyfactor.estimation.wls import WlsSettings, solve_wls
from skyfactor.experiments.datasets.data_root import data_root
from skyfactor.experiments.spp import load_rinex
from skyfactor.gnss.frames import llh_to_ecef
from skyfactor.gnss.weighting import weighting_from_name

HK = data_root() / "hk_tst_20190428_ublox_kinematic"


def horizontal_errors_m(sol: Solution, truth: np.ndarray) -> tuple[np.ndarray, int]:
    """Horizontal errors of solved epochs that have truth (TOW rounded to the second) and the truth count."""
    by_tow = {int(r[1]): r for r in truth}
    errs = []
    n_truth = 0
    for i, tow in enumerate(np.round(sol.tow_s).astype(int).tolist()):
        if tow not in by_tow:
            continue
        n_truth += 1
        if not sol.ok[i]:
            continue
        r = by_tow[tow]
        lat, lon = np.deg2rad(r[2]), np.deg2rad(r[3])
        d = sol.p_ecef_m[i] - llh_to_ecef(np.array([[lat, lon, r[4]]]))[0]
        e = -np.sin(lon) * d[0] + np.cos(lon) * d[1]
        n = -np.sin(lat) * np.cos(lon) * d[0] - np.sin(lat) * np.sin(lon) * d[1] + np.cos(lat) * d[2]
        errs.append(float(np.hypot(e, n)))
    return np.asarray(errs), n_truth


CPU_S: dict[str, float] = {}
"""Median CPU time [s] of each function of the last :func:`timed` call, by name."""


def timed(fs: dict[str, Callable[[], Solution]], runs: int) -> tuple[dict[str, Solution], dict[str, float]]:
    """Solutions and median solve times [s] of ``fs``, run interleaved (so that a change of load hits all);
    their median CPU times go to :data:`CPU_S`."""
    sols = {name: f() for name, f in fs.items()}
    times: dict[str, list[float]] = {name: [] for name in fs}
    cpu: dict[str, list[float]] = {name: [] for name in fs}
    for _ in range(runs):
        for name, f in fs.items():
            t0, c0 = time.perf_counter(), time.process_time()
            f()
            times[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    CPU_S.clear()
    CPU_S.update({name: statistics.median(c) for name, c in cpu.items()})
    return sols, {name: statistics.median(t) for name, t in times.items()}


def agreement(a: Solution, b: Solution) -> tuple[bool, float, float]:
    """Statuses equal, max position difference [m] and max relative covariance difference over common ok."""
    ok = a.ok & b.ok
    d = np.linalg.norm(a.p_ecef_m[ok] - b.p_ecef_m[ok], axis=1)
    scale = np.abs(a.cov_ecef_m2[ok]).max(axis=(1, 2))
    rel = np.abs(a.cov_ecef_m2[ok] - b.cov_ecef_m2[ok]).max(axis=(1, 2)) / scale
    return bool(np.all(a.status == b.status)), float(d.max()), float(rel.max())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--robust", action="store_true", help="also wls-fde, fg-huber, fg-dcs")
    args = ap.parse_args()
    if not HK.is_dir():
        print(f"shared recording not found at {HK}", file=sys.stderr)
        return 1
    _, nav, table = load_rinex(
        HK / "COM3_190428_124409.obs", [HK / "hksc1180.19n", HK / "hksc1180.19b"], ("G", "C", "E")
    )
    truth = np.loadtxt(HK / "groundTruth_TST.csv", delimiter=",")
    n_ep = table.n_epochs
    bds = nav.iono_bds
    print(f"HK 2019: {n_ep} epochs, {table.sat.size} records; medians of {args.runs} runs (solve only)")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    for wname in ("rtklib", "cn0-elevation"):
        ws = WlsSettings(weighting=weighting_from_name(wname))
        fg_default, fg_prev = GraphSettings(wls=ws), GraphSettings(wls=ws, start=GraphStart.PREVIOUS)
        sols, t = timed(
            {
                "wls": partial(solve_wls, table, nav.iono_gps, ws, iono_bds=bds),
                "fg": partial(solve_graph, table, nav.iono_gps, fg_default, iono_bds=bds),
                "fg/prev": partial(solve_graph, table, nav.iono_gps, fg_prev, iono_bds=bds),
            },
            args.runs,
        )
        print(
            f"[{wname}] wls {n_ep / t['wls']:6.0f} epochs/s (CPU time: {n_ep / CPU_S['wls']:6.0f} epochs/s)"
        )
        for name in ("fg", "fg/prev"):
            fg = sols[name]
            same, dp, rel = agreement(sols["wls"], fg)
            print(
                f"[{wname}] {name:7s} {n_ep / t[name]:6.0f} epochs/s (CPU time: {n_ep / CPU_S[name]:6.0f} epochs/s; "
                f"{t[name] / t['wls']:.2f} x WLS time, "
                f"mean {fg.n_iter[fg.ok].mean():.2f} iterations) | statuses equal: {same} | "
                f"max |dp| {dp:.2e} m | max rel cov {rel:.2e}"
            )
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    methods: list[tuple[str, Callable[[], Solution]]] = [
        ("wls", lambda: solve_wls(table, nav.iono_gps, WlsSettings(), iono_bds=bds)),
        ("fg", lambda: solve_graph(table, nav.iono_gps, GraphSettings(), iono_bds=bds)),
    ]
    if args.robust:
        methods += [
            ("wls-fde", lambda: solve_wls_fde(table, nav.iono_gps, FdeSettings(), iono_bds=bds)),
            (
                "wls-fde3",
                lambda: solve_wls_fde(table, nav.iono_gps, FdeSettings(max_exclusions=3), iono_bds=bds),
            ),
            (
                "fg-huber",
                lambda: solve_graph(
                    table, nav.iono_gps, GraphSettings(kernel=RobustKernel.HUBER), iono_bds=bds
                ),
            ),
            (
                "fg-dcs",
                lambda: solve_graph(
                    table, nav.iono_gps, GraphSettings(kernel=RobustKernel.DCS), iono_bds=bds
                ),
            ),
        ]
    print("horizontal error against truth (rtklib weighting; RTKLIB: RMS 24.0 m, p95 44.1 m)")
    for name, f in methods:
        t0 = time.perf_counter()
        sol = f()
        dt = time.perf_counter() - t0
        e, n_truth = horizontal_errors_m(sol, truth)
        print(
            f"  {name:9s} RMS {np.sqrt(np.mean(e**2)):6.2f} m  p95 {np.percentile(e, 95):6.2f} m  "
            f"solved {e.size}/{n_truth}  ({dt:.2f} s)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
