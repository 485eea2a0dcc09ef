"""Benchmark: sky segmentation + visibility of 30 satellites on a 1024 x 1024 fish-eye image.

Run: ``.venv/bin/python benchmarks/bench_visibility.py [--repeats 50] [--threads 1]``. Uses a real image from
the shared ``fisheye_sky_urban`` set resized to 1024 x 1024 when it is present, else a drawn one. Prints
medians [ms] of wall time and of process CPU time (``time.process_time``, all threads of the process): on a
shared, loaded machine the CPU time is the figure to compare (with ``--threads 1`` it is what one idle core
would take). The learned network runs at its own input resolution (160 x 160 for ``sky_unet``, logits at
80 x 80 upsampled to 160); the logistic rows at the work size shown.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

import numpy as np

from skyfactor.experiments.datasets.data_root import data_root


def _image() -> tuple[np.ndarray, str]:
    import cv2

    path = data_root() / "fisheye_sky_urban" / "images" / "280399.jpg"
    if path.exists():
        img = cv2.imread(str(path))
        # the circle (r ~ 462 of 926) scaled to fill the 1024 frame
        return cv2.resize(img, (1024, 1024), interpolation=cv2.INTER_AREA), str(path)
    rng = np.random.default_rng(0)
    img = rng.integers(100, 255, (1024, 1024, 3), dtype=np.uint8)
    return img, "random image (shared data absent)"


CPU_MS: dict[int, float] = {}
"""CPU-time median of the last :func:`_median_ms` call, by id of the function (read by :func:`_both`)."""


def _median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up (imports, allocations)
    t, c = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        t.append(time.perf_counter() - t0)
        c.append(time.process_time() - c0)
    CPU_MS[id(fn)] = 1e3 * float(np.median(c))
    return 1e3 * float(np.median(t))


def _both(fn: Callable[[], object], repeats: int) -> str:
    wall = _median_ms(fn, repeats)
    return f"{wall:6.2f} ms wall / {CPU_MS[id(fn)]:6.2f} ms CPU"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--threads", type=int, default=0, help="cv2 threads (0: OpenCV's default)")
    args = parser.parse_args()

    import cv2

    if args.threads:
        cv2.setNumThreads(args.threads)

    from skyfactor.perception.camera import DEFAULT_CAMERA
    from skyfactor.perception.sky import FisheyeCircle, SkySettings, segment_sky, segment_sky_paper
    from skyfactor.perception.visibility import classify_satellites

    img, source = _image()
    rng = np.random.default_rng(1)
    el = rng.uniform(math.radians(5), math.radians(85), 30)
    az = rng.uniform(0, 2 * math.pi, 30)
    circle = FisheyeCircle(*DEFAULT_CAMERA.principal_point, DEFAULT_CAMERA.horizon_radius_px())
    print(f"image: {source}; cv2 threads: {cv2.getNumThreads()}")
    from skyfactor.perception.sky import segment_sky_learned
    from skyfactor.perception.sky_net import load_network

    net = load_network()
    n = net.spec.input_size_px
    seg = segment_sky_learned(img, net, circle)
    print(
        f"learned ({net.name}, input {n}x{n}, logits {n // 2}x{n // 2}): segmentation "
        + _both(lambda: segment_sky_learned(img, net, circle), args.repeats)
    )
    print(
        "  network forward only (cv2.dnn): "
        + _both(lambda: net.logits(np.zeros((1, 4, n, n), np.float32)), args.repeats)
    )
    print(
        "  visibility(30): "
        + _both(lambda: classify_satellites(seg, DEFAULT_CAMERA, el, az, 0.3), args.repeats)
    )
    print(
        "  segmentation + visibility(30): "
        + _both(
            lambda: classify_satellites(segment_sky_learned(img, net, circle), DEFAULT_CAMERA, el, az, 0.3),
            args.repeats,
        )
    )
    for work in (128, 256, 512):
        st = SkySettings(work_size_px=work)
        seg = segment_sky(img, st, circle)
        t_seg = _median_ms(lambda st=st: segment_sky(img, st, circle), args.repeats)
        t_vis = _median_ms(
            lambda seg=seg: classify_satellites(seg, DEFAULT_CAMERA, el, az, 0.3), args.repeats
        )
        t_all = _median_ms(
            lambda st=st: classify_satellites(segment_sky(img, st, circle), DEFAULT_CAMERA, el, az, 0.3),
            args.repeats,
        )
        print(
            f"default work {work:4d}px: segmentation {t_seg:6.2f} ms, visibility(30) {t_vis:5.2f} ms, "
            f"total {t_all:6.2f} ms"
        )
    t_mask = _median_ms(lambda: segment_sky(img, SkySettings(), circle).mask, args.repeats)
    print(f"default work  256px + full-resolution mask: {t_mask:6.2f} ms")
    t_auto = _median_ms(lambda: classify_satellites(img, DEFAULT_CAMERA, el, az, 0.3), args.repeats)
    print(f"default from the colour image (segments inside): total {t_auto:6.2f} ms")
    t_paper = _median_ms(
        lambda: classify_satellites(
            segment_sky_paper(img, circle=circle), DEFAULT_CAMERA, el, az, 0.3, method="paper"
        ),
        args.repeats,
    )
    print(f"paper segmentation + paper rule (30): total {t_paper:6.2f} ms")


if __name__ == "__main__":
    main()
