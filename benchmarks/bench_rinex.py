"""Benchmark: RINEX parsing and satellite states on the shared real recordings (medians of several runs).

Targets (issue 2): the Hong Kong 2019 observation file parses in well under 0.3 s; satellite states for all
of its records cost well under 0.2 s. Usage: ``python benchmarks/bench_rinex.py [--runs N]``. Prints the
median wall time and the median CPU time (``time.process_time``: less disturbed by other jobs on a shared
machine) of each step, and the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

from skyfactor.experiments.datasets.data_root import data_root

REAL = data_root()
FILES = {
    "HK 2019 obs (RINEX 3.03)": REAL / "hk_tst_20190428_ublox_kinematic" / "COM3_190428_124409.obs",
    "Nagoya rover obs (RINEX 3.04)": REAL / "nagoya_static_20240624_mosaicx5" / "rover.obs",
    "GSI 0759 obs (RINEX 2.10)": REAL / "gsi0759_20050402_gps_static" / "07590920.05o",
}


CPU_S: list[float] = []
"""The median CPU time [s] of each :func:`_median_s` call, in call order."""


def _median_s(fn: Callable[[], object], runs: int) -> float:
    """Median wall time [s] of ``runs`` calls of ``fn``; their median CPU time goes to :data:`CPU_S`."""
    times, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    CPU_S.append(statistics.median(cpu))
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    from skyfactor.gnss.epoch import build_measurements
    from skyfactor.gnss.rinex_nav import read_nav
    from skyfactor.gnss.rinex_obs import read_obs

    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    for label, path in FILES.items():
        if not path.exists():
            print(f"{label}: skipped, {path} not found")
            continue
        t = _median_s(lambda path=path: read_obs(path), args.runs)
        print(f"{label}: read_obs median {t * 1e3:.1f} ms, CPU {CPU_S[-1] * 1e3:.1f} ms ({args.runs} runs)")
    hk = REAL / "hk_tst_20190428_ublox_kinematic"
    if hk.exists():
        obs = read_obs(hk / "COM3_190428_124409.obs")
        nav = read_nav([hk / "hksc1180.19n", hk / "hksc1180.19b"])
        t = _median_s(lambda: build_measurements(obs, nav, systems=("G", "C", "E")), args.runs)
        print(f"HK 2019: measurement table incl. satellite states for {obs.sat.size} records: "
              f"median {t * 1e3:.1f} ms, CPU {CPU_S[-1] * 1e3:.1f} ms "
              f"(target < 200 ms: {'met' if t < 0.2 else 'NOT met'})")  # fmt: skip
        t = _median_s(lambda: read_nav([hk / "hksc1180.19n", hk / "hksc1180.19b"]), args.runs)
        print(f"HK 2019 nav (GPS + BeiDou): read_nav median {t * 1e3:.1f} ms, CPU {CPU_S[-1] * 1e3:.1f} ms")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
