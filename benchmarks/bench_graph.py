"""Benchmark: per-epoch graph vs WLS on the Hong Kong 2019 recording (exactness, speed, accuracy).

    .venv/bin/python benchmarks/bench_graph.py [--runs 5] [--robust]

Loads once, then times the solve only (medians of ``--runs`` runs): WLS, the per-epoch graph (``fg``), and with
``--robust`` also ``wls-fde``, ``fg-huber``, ``fg-dcs``. Checks graph vs WLS on every epoch with both weighting
models (position 1e-6 m, covariance 1e-9 relative) and prints the horizontal RMS against the truth file.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from skyfactor.estimation.graph import GraphSettings, RobustKernel, solve_graph
from skyfactor.estimation.raim import FdeSettings, solve_wls_fde
from skyfactor.estimation.solution import Solution
from skyfactor.estimation.wls import WlsSettings, solve_wls
from skyfactor.experiments.spp import load_rinex
from skyfactor.gnss.frames import llh_to_ecef
from skyfactor.gnss.weighting import weighting_from_name

SHARED = Path(os.environ.get("SKYFACTOR_SHARED_DATA", Path(__file__).parents[1] / ".." / "shared" / "data"))
HK = (SHARED / "real" / "hk_tst_20190428_ublox_kinematic").resolve()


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


def timed(f: Callable[[], Solution], runs: int) -> tuple[Solution, float]:
    times = []
    sol = f()
    for _ in range(runs):
        t0 = time.perf_counter()
        sol = f()
        times.append(time.perf_counter() - t0)
    return sol, statistics.median(times)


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
    kw = {"iono_bds": nav.iono_bds}
    print(f"HK 2019: {n_ep} epochs, {table.sat.size} records; medians of {args.runs} runs (solve only)")
    for wname in ("rtklib", "cn0-elevation"):
        ws = WlsSettings(weighting=weighting_from_name(wname))
        wls, t_w = timed(lambda ws=ws: solve_wls(table, nav.iono_gps, ws, **kw), args.runs)
        fg, t_g = timed(
            lambda ws=ws: solve_graph(table, nav.iono_gps, GraphSettings(wls=ws), **kw), args.runs
        )
        ok = wls.ok & fg.ok
        d = np.linalg.norm(wls.p_ecef_m[ok] - fg.p_ecef_m[ok], axis=1)
        scale = np.abs(wls.cov_ecef_m2[ok]).max(axis=(1, 2))
        rel = np.abs(wls.cov_ecef_m2[ok] - fg.cov_ecef_m2[ok]).max(axis=(1, 2)) / scale
        same = bool(np.all(wls.status == fg.status))
        print(
            f"[{wname}] wls {n_ep / t_w:8.0f} epochs/s | fg {n_ep / t_g:6.0f} epochs/s "
            f"(mean {fg.n_iter[fg.ok].mean():.2f} iterations) | statuses equal: {same} | "
            f"max |dp| {d.max():.2e} m | max rel cov {rel.max():.2e}"
        )
    methods: list[tuple[str, Callable[[], Solution]]] = [
        ("wls", lambda: solve_wls(table, nav.iono_gps, WlsSettings(), **kw)),
        ("fg", lambda: solve_graph(table, nav.iono_gps, GraphSettings(), **kw)),
    ]
    if args.robust:
        methods += [
            ("wls-fde", lambda: solve_wls_fde(table, nav.iono_gps, FdeSettings(), **kw)),
            ("wls-fde3", lambda: solve_wls_fde(table, nav.iono_gps, FdeSettings(max_exclusions=3), **kw)),
            (
                "fg-huber",
                lambda: solve_graph(table, nav.iono_gps, GraphSettings(kernel=RobustKernel.HUBER), **kw),
            ),
            (
                "fg-dcs",
                lambda: solve_graph(table, nav.iono_gps, GraphSettings(kernel=RobustKernel.DCS), **kw),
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
