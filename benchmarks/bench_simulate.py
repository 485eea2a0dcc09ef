"""Benchmark and realism report of the simulator.

    .venv/bin/python benchmarks/bench_simulate.py speed [--epochs 300] [--out DIR]
    .venv/bin/python benchmarks/bench_simulate.py realism [--epochs 300] [--seeds 101,102,103] [--scenes a,b]

``speed`` times ``skyfactor simulate canyon-regular`` (whole recording, sensors included) and prints the
wall and CPU time, the stage times and the recording size. ``realism`` simulates the GNSS part of both
built-in canyons on fresh seeds and prints the paper's figures: received / LOS / NLOS satellites per epoch,
NLOS fraction, epochs with 0-2 LOS satellites, and the WLS (cn0-elevation weighting, G+C) 2-D error mean and
max against the truth.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _speed(epochs: int, out: Path | None) -> int:
    from skyfactor.experiments.simulation import load_scene, simulate

    out_dir = out or Path(tempfile.mkdtemp(prefix="skyfactor_bench_"))
    t0, c0 = time.perf_counter(), time.process_time()
    res = simulate(load_scene("canyon-regular"), out_dir, epochs=epochs, seed=1)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    stages = ", ".join(f"{k} {v:.1f}s" for k, v in res.timing_s.items())
    print(
        f"canyon-regular {epochs} epochs: {wall:.1f} s wall, {cpu:.1f} s CPU (all threads; the figure to compare "
        f"on a shared machine) ({stages}); {res.size_bytes / 1e6:.1f} MB in {out_dir}"
    )
    return 0


def _realism(epochs: int, seeds: list[int], scenes: list[str]) -> int:
    from skyfactor.estimation.wls import WlsSettings
    from skyfactor.experiments.simulation import Simulator, load_scene, signal_stats
    from skyfactor.experiments.simulation.recording import write_gnss_files
    from skyfactor.experiments.spp import run_spp
    from skyfactor.gnss.frames import ecef_to_enu
    from skyfactor.gnss.weighting import Cn0ElevationWeighting

    settings = WlsSettings(systems=("G", "C"), weighting=Cn0ElevationWeighting())
    for name in scenes:
        for seed in seeds:
            sim = Simulator(load_scene(name), epochs, seed)
            rec = sim.run_gnss()
            s = signal_stats(rec)
            with tempfile.TemporaryDirectory() as tmp:
                files = write_gnss_files(sim, rec, Path(tmp))
                sol = run_spp(files["obs"], [files["nav"]], settings).solution
            truth = sim.model.enu_to_ecef(sim.trajectory.at(rec.t_rel_s).p_enu_m)
            enu = np.array([ecef_to_enu(p, t) for p, t in zip(sol.p_ecef_m, truth, strict=True)])
            e2 = np.hypot(enu[:, 0], enu[:, 1])
            print(
                f"{name:17s} seed {seed:4d}: received {s['received_mean']:5.2f}  LOS {s['los_mean']:4.2f}  "
                f"NLOS {s['nlos_mean']:5.2f}  NLOS {100 * s['nlos_fraction']:5.1f}%  "
                f"epochs with 0-2 LOS {int(s['epochs_0_2_los']):3d}/{epochs}  "
                f"WLS 2D mean {np.nanmean(e2):5.1f} m max {np.nanmax(e2):6.1f} m  "
                f"avail {np.mean(np.isfinite(e2)):.2f}"
            )
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("what", choices=["speed", "realism"])
    p.add_argument("--epochs", type=int, default=300)
    p.add_argument("--seeds", default="101,102,103")
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--scenes", default="canyon-regular,canyon-irregular", help="realism: scenes to simulate")
    a = p.parse_args(argv)
    if a.what == "speed":
        return _speed(a.epochs, a.out)
    return _realism(a.epochs, [int(x) for x in a.seeds.split(",")], a.scenes.split(","))


if __name__ == "__main__":
    sys.exit(main())
