"""Benchmark: reading 1,800 epochs of ``ublox_msgs/RxmRAWX`` messages from a bag (issue 18 target <= 1 s).

Two bags: a synthetic 1,800-epoch drive (seeded: 32 satellites of G/R/E/C/J, GPS and Galileo on two
frequencies, about 40 measurements per message) written as ROS1 and ROS2, and the shared Hong Kong 2019 RINEX
file converted to a ROS1 bag (1,760 epochs; skipped without the data). Per bag: the first read in a fresh
process (rosbags imported, typestore built) and the median of ``--runs`` reads in one process, wall clock and
CPU time (``time.process_time``; the machine is shared, CPU time is the steadier figure), with the numpy
decoder and with rosbags' deserialiser (``fast=False``) for comparison.

Usage: ``python benchmarks/bench_bag_gnss.py [--runs N] [--epochs 1800]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from skyfactor.experiments.datasets.data_root import data_root

HK_OBS = data_root() / "hk_tst_20190428_ublox_kinematic" / "COM3_190428_124409.obs"
TARGET_S = 1.0


def synthetic_obs(n_epochs: int, seed: int = 0):  # type: ignore[no-untyped-def]
    """A 1 Hz drive of ``n_epochs`` with u-blox time tags (x.997 .. x.001) and 32 satellites in view."""
    from skyfactor.gnss.obsdata import ObsData, ObsHeader

    rng = np.random.default_rng(seed)
    sats = [f"G{i:02d}" for i in range(1, 11)] + [f"E{i:02d}" for i in range(1, 8)]
    sats += [f"C{i:02d}" for i in range(1, 11)] + ["R01", "R07", "R13", "J02", "J03"]
    types = {
        "G": ("C1C", "L1C", "D1C", "S1C", "C2L", "L2L", "D2L", "S2L"),
        "E": ("C1C", "L1C", "D1C", "S1C", "C7Q", "L7Q", "D7Q", "S7Q"),
        "C": ("C2I", "L2I", "D2I", "S2I"),
        "R": ("C1C", "L1C", "D1C", "S1C"),
        "J": ("C1C", "L1C", "D1C", "S1C"),
    }
    m = n_epochs * len(sats)
    sat = np.tile(np.array(sats, dtype="<U3"), n_epochs)
    ep = np.repeat(np.arange(n_epochs, dtype=np.int32), len(sats))
    obs = {}
    for c in sorted({c for cs in types.values() for c in cs}):
        lo, hi = {"C": (2.0e7, 3.8e7), "L": (1.0e8, 2.0e8), "D": (-4e3, 4e3), "S": (20, 50)}[c[0]]
        v = np.round(rng.uniform(lo, hi, m), 3 if c[0] != "S" else 0)
        has = np.isin(sat.astype("<U1"), [s for s, cs in types.items() if c in cs])
        obs[c] = np.where(has, v, np.nan)
    tow = 45873.997 + np.arange(n_epochs) + rng.choice([0.0, 0.001, 0.004, -0.004], n_epochs)
    header = ObsHeader(obs_types=types, leap_seconds=18, glonass_slots={"R01": 1, "R07": 5, "R13": -2})
    zeros = {c: np.zeros(m, np.int8) for c in obs}
    return ObsData(
        header, np.full(n_epochs, 2051, np.int64), tow, np.zeros(n_epochs, np.int8), np.arange(1, n_epochs + 1),
        np.full(n_epochs, np.nan), ep, sat, obs, zeros, dict(zeros), (), (),
    )  # fmt: skip


def _cold(bag: Path, fast: bool) -> tuple[float, float]:
    code = (
        "import time; t = time.perf_counter(); c = time.process_time()\n"
        "from skyfactor.experiments.datasets.bag_gnss import read_rawx\n"
        f"r = read_rawx({str(bag)!r}, fast={fast})\n"
        "print(time.perf_counter() - t, time.process_time() - c, r.data.n_epochs)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    return float(out[0]), float(out[1])


def _warm(bag: Path, fast: bool, runs: int) -> tuple[float, float, int]:
    from skyfactor.experiments.datasets.bag_gnss import read_rawx

    walls, cpus = [], []
    n = 0
    for _ in range(runs):
        t, c = time.perf_counter(), time.process_time()
        n = read_rawx(bag, fast=fast).data.n_epochs
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus), n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--epochs", type=int, default=1800)
    args = ap.parse_args()
    from skyfactor.experiments.datasets.bag_gnss import write_rawx_bag

    with tempfile.TemporaryDirectory() as tmp:
        bags: dict[str, Path] = {}
        syn = synthetic_obs(args.epochs)
        bags[f"synthetic {args.epochs} epochs, ROS1"] = write_rawx_bag(Path(tmp) / "syn.bag", syn)
        bags[f"synthetic {args.epochs} epochs, ROS2"] = write_rawx_bag(Path(tmp) / "syn_ros2", syn, ros2=True)
        if HK_OBS.exists():
            from skyfactor.gnss.rinex_obs import read_obs

            bags["HK 2019 (1760 epochs), ROS1"] = write_rawx_bag(Path(tmp) / "hk.bag", read_obs(HK_OBS))
        else:
            print(f"HK 2019: skipped, {HK_OBS} not found")
        for label, bag in bags.items():
            for fast in (True, False):
                how = "numpy decoder" if fast else "rosbags deserialiser"
                cold = [_cold(bag, fast) for _ in range(3)]
                cw = statistics.median(c[0] for c in cold)
                cc = statistics.median(c[1] for c in cold)
                ww, wc, n = _warm(bag, fast, args.runs)
                ok = "met" if cc <= TARGET_S else "NOT met"
                print(
                    f"{label}, {how}: {n} epochs; fresh process {cw:.3f} s wall / {cc:.3f} s CPU (median of 3, "
                    f"imports included); warm median {ww:.3f} s wall / {wc:.3f} s CPU ({args.runs} runs; "
                    f"target <= {TARGET_S:g} s CPU in a fresh process: {ok})"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
