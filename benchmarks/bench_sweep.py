"""Sweep engine speed: the same 8-cell sweep with 2 workers against 1, and the engine's overhead per cell.

One recording is simulated first (not timed, GNSS and truth only); the sweep runs 2 methods x 4 elevation
masks on it = 8 estimation cells, into a fresh folder for each run. Reported per worker count (median of
``--repeats`` runs): wall time, the CPU time of the driver and its workers (``RUSAGE_CHILDREN`` once the
pool is closed), and the engine overhead per cell = (wall time with 1 worker - the cells' own wall time in
the worker) / 8, which is the pool's start-up, the submission and the bookkeeping, and the same in CPU time
(driver and workers, minus the cells' own CPU time). The report itself (the
bootstrap, the figures) is timed apart.

The machine may be shared: wall-time ratios then understate the speed-up; the CPU times say how much work
there was, and ``speedup_cpu_bound`` = (1-worker wall) / (2-worker wall) is to be read with the load
average printed beside it.

    python benchmarks/bench_sweep.py [--repeats 3] [--epochs 100] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

from skyfactor.experiments.simulation import load_scene, simulate
from skyfactor.experiments.sweep import PoolEngine, load_sweep, run_sweep, write_sweep_report

SWEEP = """
[sweep]
name = "bench"
methods = ["fg", "fg-huber"]
baseline = "fg"
resamples = 500

[[recordings]]
dataset = "{dataset}"
name = "bench"

[settings]
"wls.elev_mask_deg" = [5.0, 10.0, 15.0, 20.0]
"""


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _one(sweep: Path, out: Path, workers: int) -> dict[str, float]:
    spec = load_sweep(sweep)
    c_parent, c_children = time.process_time(), _children_cpu_s()
    t0 = time.perf_counter()
    engine = PoolEngine(workers)
    try:
        run = run_sweep(spec, out, engine, progress=False, report=False)
    finally:
        engine.close()
    wall = time.perf_counter() - t0
    cpu = (time.process_time() - c_parent) + (_children_cpu_s() - c_children)
    assert not run.failed and len(run.ran) == 8, run.failed
    t1 = time.perf_counter()
    write_sweep_report(out)
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "cells_wall_s": sum(run.cell_seconds.values()),
        "cells_cpu_s": sum(run.cell_cpu_s.values()),
        "report_s": time.perf_counter() - t1,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--epochs", type=int, default=100)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        root = Path(tmp)
        rec = simulate(load_scene("canyon-regular"), root / "rec", epochs=args.epochs, seed=7, sensors=False)
        sweep = root / "bench.toml"
        sweep.write_text(SWEEP.format(dataset=rec.files["dataset"]), encoding="utf-8")
        runs: dict[int, list[dict[str, float]]] = {1: [], 2: []}
        for k in range(args.repeats):
            for workers in (1, 2):  # interleaved, so both see the same load
                r = _one(sweep, root / f"out-{workers}-{k}", workers)
                runs[workers].append(r)
                figures = ", ".join(f"{n} {v:.2f}" for n, v in r.items())
                print(f"run {k + 1}/{args.repeats}, {workers} worker(s): {figures}", flush=True)
    med = {w: {key: statistics.median(r[key] for r in rs) for key in rs[0]} for w, rs in runs.items()}
    overhead = (med[1]["wall_s"] - med[1]["cells_wall_s"]) / 8
    overhead_cpu = (med[1]["cpu_s"] - med[1]["cells_cpu_s"]) / 8  # worker start-up and imports included
    result = {
        "epochs": args.epochs,
        "repeats": args.repeats,
        "load_average": os.getloadavg(),
        "median": med,
        "speedup_wall": med[1]["wall_s"] / med[2]["wall_s"],
        "overhead_per_cell_s": overhead,
        "overhead_cpu_per_cell_s": overhead_cpu,
        "cpu_ratio_2_over_1": med[2]["cpu_s"] / med[1]["cpu_s"],
    }
    print(
        f"8 cells (2 methods x 4 masks, {args.epochs} epochs), median of {args.repeats} runs, load {os.getloadavg()}"
    )
    print("workers   wall [s]   CPU [s]   cells wall [s]   cells CPU [s]   report [s]")
    for w in (1, 2):
        m = med[w]
        print(f"{w:>7}   {m['wall_s']:8.2f}   {m['cpu_s']:7.2f}   {m['cells_wall_s']:14.2f}   "
              f"{m['cells_cpu_s']:13.2f}   {m['report_s']:10.2f}")  # fmt: skip
    print(f"speed-up 2 vs 1 worker (wall): {result['speedup_wall']:.2f} x (target >= 1.7)")
    print(f"engine overhead per cell (1 worker): {overhead:.3f} s (target < 1 s)")
    print(f"engine CPU time per cell (1 worker, driver + worker outside the cells): {overhead_cpu:.3f} s")
    print(f"CPU time 2 workers / 1 worker: {result['cpu_ratio_2_over_1']:.2f}")
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
