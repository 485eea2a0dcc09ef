"""Benchmark: the pipeline's perception stage per epoch (decode, segmentation, visibility, LiDAR delays).

Run: ``.venv/bin/python benchmarks/bench_perception.py [DIR ...] [--repeats 3] [--epochs 150]``. Each DIR is a
``skyfactor simulate`` recording; without DIR the two demo canyons (:data:`skyfactor.experiments.demo.SCENES`,
their seeds) are simulated into a temporary folder first. For each recording it runs
:func:`skyfactor.experiments.pipeline.perception.run_perception` (heading alignment over the images, then
per epoch: image decode, sky segmentation, visibility with the skyline, facade extraction and NLOS delays)
``--repeats`` times and prints the median wall time and the median CPU time (``time.process_time``, all
threads) per epoch, then a breakdown over the recording's epochs by component (median CPU ms per call).

The machine is shared: wall times are medians under whatever load there is (the load average is printed);
compare CPU times, or run ``--source`` on another checkout (e.g. ``git archive HEAD``) in the same
conditions for a ratio.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _stage(rec_dir: Path, repeats: int) -> tuple[int, float, float]:
    """(epochs, median wall ms / epoch, median CPU ms / epoch) of the perception stage."""
    from skyfactor.estimation.inputs import filled_positions
    from skyfactor.estimation.wls import WlsSettings
    from skyfactor.experiments.datasets import load_dataset
    from skyfactor.experiments.pipeline import PipelineSettings
    from skyfactor.experiments.pipeline.perception import run_perception
    from skyfactor.experiments.pipeline.reference import load_inputs, reference_solution

    cfg = load_dataset(rec_dir / "dataset.toml")
    ws = WlsSettings(systems=tuple(cfg.systems))
    inputs = load_inputs(cfg, ws, position_truth=False)
    p_ref = filled_positions(reference_solution(inputs, ws))
    st = PipelineSettings(sky_image_samples=0, progress=False)
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        run_perception(inputs.table, p_ref, cfg, ws, st)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    e = inputs.table.n_epochs
    return e, 1e3 * float(np.median(wall)) / e, 1e3 * float(np.median(cpu)) / e


def _breakdown(rec_dir: Path, n_epochs: int) -> dict[str, float]:
    """Median CPU ms per call of each component over up to ``n_epochs`` epochs of the recording."""
    from skyfactor.experiments.datasets import SensorBag, load_dataset
    from skyfactor.perception.fisheye_circle import FisheyeCircle
    from skyfactor.perception.lidar import extract_facades
    from skyfactor.perception.nlos_delay import estimate_reflections
    from skyfactor.perception.sky import segment_sky
    from skyfactor.perception.sky_models import sky_settings_for
    from skyfactor.perception.visibility import Visibility, boundary_distances, classify_satellites

    cfg = load_dataset(rec_dir / "dataset.toml")
    cam = cfg.camera
    assert cam is not None
    sig = np.genfromtxt(
        rec_dir / "truth" / "signals.csv", delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    tows = np.unique(sig["tow"])[:n_epochs]
    sky = sky_settings_for(cam.sky_model)
    grid = np.radians(np.arange(-10.0, 10.01, 0.5))
    out: dict[str, list[float]] = {k: [] for k in ("decode", "segment", "visibility", "heading sweep",
                                                    "facades", "reflections")}  # fmt: skip
    with SensorBag(cfg, np.full(tows.shape, int(sig["week"][0])), tows) as bag:
        for i, tow in enumerate(tows):
            c0 = time.process_time()
            fr = bag.frame(i, image=True, scan=False)
            out["decode"].append(time.process_time() - c0)
            if fr.image is None:
                continue
            sel = (sig["tow"] == tow) & np.isin(sig["class"], ["los", "nlos"]) & (sig["el_deg"] >= 15.0)
            el = np.radians(sig["el_deg"][sel].astype(float))
            az = np.radians(sig["az_deg"][sel].astype(float))
            model = cam.model
            c0 = time.process_time()
            seg = segment_sky(fr.image, sky, FisheyeCircle(*model.principal_point, model.horizon_radius_px()))
            out["segment"].append(time.process_time() - c0)
            c0 = time.process_time()
            call = classify_satellites(seg, model, el, az, fr.heading_rad, mount=cam.mount, skyline=True)
            out["visibility"].append(time.process_time() - c0)
            c0 = time.process_time()
            boundary_distances(seg, model, el, az, fr.heading_rad + grid, mount=cam.mount)
            out["heading sweep"].append(time.process_time() - c0)
            scan = bag.frame(i, image=False, scan=True).scan
            if scan is None:
                continue
            c0 = time.process_time()
            fs = extract_facades(scan, cfg.lidar.matrix)
            out["facades"].append(time.process_time() - c0)
            nl = call.cls == Visibility.NLOS
            c0 = time.process_time()
            estimate_reflections(fs, el[nl], az[nl], fr.heading_rad, None, skyline=call.skyline)
            out["reflections"].append(time.process_time() - c0)
    return {k: 1e3 * float(np.median(v)) if v else math.nan for k, v in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("dirs", nargs="*", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--epochs", type=int, default=150, help="epochs to simulate without DIR")
    parser.add_argument("--breakdown-epochs", type=int, default=40)
    args = parser.parse_args()
    dirs = list(args.dirs)
    if not dirs:
        from skyfactor.experiments.demo import SCENES

        tmp = Path(tempfile.mkdtemp(prefix="skyfactor-perc-"))
        for scene, seed in SCENES.items():
            d = tmp / f"{scene}-{seed}"
            subprocess.run(
                [sys.executable, "-m", "skyfactor", "simulate", scene, "--out", str(d), "--epochs",
                 str(args.epochs), "--seed", str(seed)],
                check=True, stdout=subprocess.DEVNULL,
            )  # fmt: skip
            dirs.append(d)
    import cv2

    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; cv2 threads {cv2.getNumThreads()}"
    )
    for d in dirs:
        e, wall, cpu = _stage(d, args.repeats)
        print(f"{d.name:<28} {e} epochs: perception stage {wall:7.1f} ms/epoch wall, {cpu:6.1f} ms/epoch CPU "
              f"(medians of {args.repeats})")  # fmt: skip
        parts = _breakdown(d, args.breakdown_epochs)
        print("    CPU ms per call: " + ", ".join(f"{k} {v:.2f}" for k, v in parts.items()))


if __name__ == "__main__":
    main()
