"""Fit the ``rendered`` sky-classifier weights (:data:`skyfactor.perception.sky.SKY_MODELS`) on rendered canyons.

Run: ``.venv/bin/python scripts/fit_rendered_sky.py [--frames 16] [--train-seed 9001] [--test-seed 9002]``.
Renders ``--frames`` frames of each built-in canyon with the training seed (images through the bag's JPEG
round trip, true masks from the same ray casts), fits the logistic weights (quadratic in the pixel features
unless ``--linear``) with :func:`skyfactor.perception.sky.fit_sky_classifier`, and prints them with the mean
sky IoU on frames of the test seed (other building layouts, drives, clouds) for the new weights, the shipped
ones and the real-image ``urban`` weights.
The weights in ``SKY_MODELS['rendered']`` were produced by this script with its defaults (on the canyons'
layouts before their last retuning; see the constant's docstring).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=16, help="frames per canyon for fitting")
    parser.add_argument("--test-frames", type=int, default=8, help="frames per canyon for the held-out score")
    parser.add_argument("--train-seed", type=int, default=9001)
    parser.add_argument("--test-seed", type=int, default=9002)
    parser.add_argument("--linear", action="store_true", help="linear features only (default: quadratic)")
    args = parser.parse_args()

    from skyfactor.experiments.simulation import load_scene
    from skyfactor.experiments.simulation.render import camera_from_settings
    from skyfactor.experiments.simulation.sky_pairs import sky_pairs
    from skyfactor.perception.sky import (
        SKY_MODELS,
        FisheyeCircle,
        SkySettings,
        fit_sky_classifier,
        segment_sky,
        sky_iou,
    )

    def frames(seed: int, n: int) -> list[tuple[np.ndarray, np.ndarray, FisheyeCircle, str]]:
        out = []
        for name in ("canyon-regular", "canyon-irregular"):
            scene = load_scene(name)
            cam = camera_from_settings(scene.camera)
            circle = FisheyeCircle(*cam.principal_point, cam.horizon_radius_px())
            out += [(p.image_bgr, p.sky_mask, circle, name) for p in sky_pairs(scene, seed, n, 300.0)]
        return out

    t0 = time.perf_counter()
    train = frames(args.train_seed, args.frames)
    test = frames(args.test_seed, args.test_frames)
    print(f"rendered {len(train)} + {len(test)} frames in {time.perf_counter() - t0:.1f} s")
    weights = fit_sky_classifier(
        [t[0] for t in train],
        [t[1] for t in train],
        circles=[t[2] for t in train],
        max_samples=200_000,
        quadratic=not args.linear,
    )
    print(f"weights = {weights}")
    for label, w in (
        ("fitted", weights),
        ("urban", SKY_MODELS["urban"]),
        ("shipped rendered", SKY_MODELS["rendered"]),
    ):
        st = SkySettings(weights=w)
        per: dict[str, list[float]] = {}
        for img, mask, circle, name in test:
            per.setdefault(name, []).append(sky_iou(segment_sky(img, st, circle=circle).mask, mask, circle))
        print(f"{label:>16}: held-out IoU " + ", ".join(f"{k} {np.mean(v):.3f}" for k, v in per.items()))


if __name__ == "__main__":
    main()
