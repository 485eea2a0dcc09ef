"""Benchmark: the sliding-window estimator on the shared Hong Kong 2019 recording (G+C, GNSS only).

Target (issue 7): >= 200 epochs/s on the 2-core reference machine, timing ``solve_window`` (its WLS start and
per-record evaluation included; reading RINEX and the satellite states excluded, as they are shared by every
estimator). Also prints the horizontal RMS against the truth (target <= 12 m; RTKLIB single point: 24.0 m).
Usage: ``python benchmarks/bench_window.py [--runs N] [--lag-s L]``; prints the median, min and max.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
HK = REPO.parent / "shared" / "data" / "real" / "hk_tst_20190428_ublox_kinematic"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--lag-s", type=float, default=None)
    args = ap.parse_args()
    if not HK.exists():
        print(f"skipped: {HK} not found")
        return 0
    from skyfactor.estimation.window import WindowSettings, solve_window
    from skyfactor.experiments.spp import load_rinex
    from skyfactor.gnss.frames import ecef_to_enu, llh_to_ecef

    _, nav, table = load_rinex(
        HK / "COM3_190428_124409.obs", [HK / "hksc1180.19n", HK / "hksc1180.19b"], ("G", "C")
    )
    base = WindowSettings()
    settings = replace(base, wls=replace(base.wls, systems=("G", "C")))
    if args.lag_s is not None:
        settings = replace(settings, lag_s=args.lag_s)
    times = []
    sol = None
    for _ in range(args.runs):
        t0 = time.perf_counter()
        sol = solve_window(table, nav.iono_gps, settings, iono_bds=nav.iono_bds)
        times.append(time.perf_counter() - t0)
    assert sol is not None
    truth = {int(r[1]): r for r in np.loadtxt(HK / "groundTruth_TST.csv", delimiter=",")}
    err = []
    for i in np.flatnonzero(sol.ok):
        r = truth.get(int(np.round(sol.tow_s[i])))
        if r is not None:
            o = llh_to_ecef([np.deg2rad(r[2]), np.deg2rad(r[3]), r[4]])
            err.append(float(np.linalg.norm(ecef_to_enu(sol.p_ecef_m[i][None, :], o)[0, :2])))
    n = table.n_epochs
    med = statistics.median(times)
    print(
        f"window HK 2019, {n} epochs, lag {settings.lag_s:g} s: median {med:.3f} s ({n / med:.0f} epochs/s), "
        f"min {min(times):.3f} s, max {max(times):.3f} s over {args.runs} runs; "
        f"{int(sol.ok.sum())}/{n} solved; horizontal RMS {np.sqrt(np.mean(np.square(err))):.2f} m over "
        f"{len(err)} truth epochs"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
