"""Grouped cross-validation of sky segmentation on the 66 shared real fish-eye images.

Run (after ``scripts/train_sky_segmenter.py --cv --out CV``)::

    nice -n 10 .venv/bin/python benchmarks/eval_sky_segmentation.py --cv CV --out benchmarks/results/sky_cv

For each fold of ``CV/folds.json`` (a stretch of drive, all sources together) the held-out images are scored by

- ``learned``: the fold's network (``CV/fold<k>.onnx``), trained without the fold;
- ``logistic-cv``: today's logistic classifier with its weights refitted on the fold's training images
  (:func:`skyfactor.perception.sky.fit_sky_classifier`, binary sky labels);
- ``paper``: the paper's adaptive threshold (nothing fitted; its constants were tuned on three of the 11
  ``fisheye_sky_urban`` images, so it is slightly flattered there);
- ``logistic-urban``: the shipped ``urban`` weights, fitted on the 11 ``fisheye_sky_urban`` images: a
  training-set figure on those 11, shown for comparison only.

Writes ``OUT.md`` (per-fold and per-image tables) and ``OUT.json``. Sky IoU counts the fish-eye circle only;
three-class IoU (sky, vegetation, building) is reported for the learned model on the three-class images,
both as the mean over images of the mean of the three class IoUs and pooled per class.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent


def _trainer() -> Any:
    spec = importlib.util.spec_from_file_location(
        "train_sky_segmenter", HERE.parent / "scripts" / "train_sky_segmenter.py"
    )
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["train_sky_segmenter"] = mod
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--cv", required=True, type=Path, help="folder written by train_sky_segmenter.py --cv"
    )
    parser.add_argument("--out", required=True, type=Path, help="output stem (writes .md and .json)")
    parser.add_argument("--logistic-samples", type=int, default=200_000)
    parser.add_argument(
        "--folds",
        default="",
        help="comma-separated fold indices to score (default: all); a subset is a probe, not the CV",
    )
    args = parser.parse_args()

    import cv2

    from skyfactor.experiments.datasets.data_root import data_root
    from skyfactor.perception.fisheye_circle import detect_circle
    from skyfactor.perception.sky import (
        SkySettings,
        class_iou,
        fit_sky_classifier,
        segment_sky,
        segment_sky_learned,
        segment_sky_paper,
        sky_iou,
    )
    from skyfactor.perception.sky_net import load_network_file

    tr = _trainer()
    samples = tr.list_samples(data_root())
    manifest = json.loads((args.cv / "folds.json").read_text(encoding="utf-8"))
    by_key = {(s.ident, s.source): s for s in samples}
    loaded: dict[tuple[int, str], tuple[np.ndarray, np.ndarray, Any]] = {}
    for s in samples:
        img = cv2.imread(str(s.image_path), cv2.IMREAD_COLOR)
        mask = cv2.imread(str(s.mask_path), cv2.IMREAD_GRAYSCALE)
        if s.kind == "binary":
            mask = np.where(mask > 127, 255, 0).astype(np.uint8)
        loaded[(s.ident, s.source)] = (img, mask, detect_circle(img))

    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    chosen = [int(v) for v in args.folds.split(",")] if args.folds else list(range(len(manifest["folds"])))
    for k, fold in enumerate(manifest["folds"]):
        if k not in chosen:
            continue
        held = [(im["id"], im["source"]) for im in fold["images"]]
        train_keys = [key for key in by_key if key not in set(held)]
        net = load_network_file(args.cv / f"fold{k}")
        w = fit_sky_classifier(
            [loaded[key][0] for key in train_keys],
            [np.where(loaded[key][1] > 191, 255, 0).astype(np.uint8) for key in train_keys],
            circles=[loaded[key][2] for key in train_keys],
            max_samples=args.logistic_samples,
        )
        st_cv = SkySettings(weights=w)
        for key in held:
            img, truth, circ = loaded[key]
            s = by_key[key]
            seg = segment_sky_learned(img, net, circ)
            row: dict[str, Any] = {
                "fold": k,
                "id": s.ident,
                "source": s.source,
                "kind": s.kind,
                "learned": sky_iou(seg.mask, truth, circ),
                "logistic-cv": sky_iou(segment_sky(img, st_cv, circ).mask, truth, circ),
                "paper": sky_iou(segment_sky_paper(img, circle=circ), truth, circ),
                "logistic-urban": sky_iou(segment_sky(img, SkySettings(), circ).mask, truth, circ),
            }
            if s.kind == "three":
                row["learned-3class"] = list(class_iou(seg.class_mask, truth, circ))
            rows.append(row)
        print(f"fold {k} ({fold['name']}): {len(held)} images, {time.perf_counter() - t0:.0f} s", flush=True)

    methods = ["learned", "logistic-cv", "paper", "logistic-urban"]
    summary = _summarise(rows, methods, manifest)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(
        json.dumps({"summary": summary, "images": rows}, indent=1) + "\n", encoding="utf-8"
    )
    md = _markdown(rows, methods, summary, manifest, args)
    args.out.with_suffix(".md").write_text(md, encoding="utf-8")
    print(md)


def _summarise(rows: list[dict[str, Any]], methods: list[str], manifest: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"all": {}, "folds": [], "fisheye_sky_urban": {}}
    for m in methods:
        v = np.array([r[m] for r in rows])
        out["all"][m] = {
            "mean": float(v.mean()),
            "min": float(v.min()),
            "n": len(v),
            "below_0.80": int((v < 0.80).sum()),
        }
        u = np.array([r[m] for r in rows if r["source"] == "fisheye_sky_urban"])
        out["fisheye_sky_urban"][m] = {"mean": float(u.mean()) if u.size else None, "n": int(u.size)}
    for k, fold in enumerate(manifest["folds"]):
        fr = [r for r in rows if r["fold"] == k]
        if not fr:
            continue
        out["folds"].append(
            {"name": fold["name"], "n": len(fr), **{m: float(np.mean([r[m] for r in fr])) for m in methods}}
        )
    three = [r["learned-3class"] for r in rows if "learned-3class" in r]
    if three:
        a = np.array(three)
        out["three_class"] = {
            "n": len(three),
            "mean_of_image_means": float(a.mean(axis=1).mean()),
            "min_image_mean": float(a.mean(axis=1).min()),
            "per_class_mean": {
                c: float(a[:, i].mean()) for i, c in enumerate(("sky", "vegetation", "building"))
            },
        }
    return out


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def _markdown(
    rows: list[dict[str, Any]],
    methods: list[str],
    summary: dict[str, Any],
    manifest: dict[str, Any],
    args: Any,
) -> str:
    lines = [
        f"# Sky segmentation: grouped cross-validation on {len(rows)} shared real fish-eye images",
        "",
        f"Folds: whole stretches of drive (id ranges, all sources together), from `{args.cv}/folds.json`; "
        f"recipe {manifest.get('recipe')}, seed {manifest.get('seed')}. Sky IoU inside the fish-eye circle. "
        "`learned` and `logistic-cv` are fitted per fold without the held-out images; `paper` fits nothing; "
        "`logistic-urban` is the shipped logistic model, fitted on the 11 `fisheye_sky_urban` images "
        "(a training-set figure there).",
        "",
    ]
    if len(summary["folds"]) < len(manifest["folds"]):
        lines += [
            f"**Probe, not the cross-validation**: {len(summary['folds'])} of {len(manifest['folds'])} folds "
            "scored; the figures cover their held-out images only.",
            "",
        ]
    lines += [
        "| | " + " | ".join(methods) + " |",
        "|---|" + "---|" * len(methods),
        "| mean sky IoU, all "
        + str(len(rows))
        + " | "
        + " | ".join(f"{summary['all'][m]['mean']:.3f}" for m in methods)
        + " |",
        "| worst image | " + " | ".join(f"{summary['all'][m]['min']:.3f}" for m in methods) + " |",
        "| images below 0.80 | " + " | ".join(str(summary["all"][m]["below_0.80"]) for m in methods) + " |",
        f"| `fisheye_sky_urban` ({summary['fisheye_sky_urban'][methods[0]]['n']}) | "
        + " | ".join(_fmt(summary["fisheye_sky_urban"][m]["mean"]) for m in methods)
        + " |",
    ]
    for f in summary["folds"]:
        lines.append(f"| fold {f['name']} ({f['n']}) | " + " | ".join(f"{f[m]:.3f}" for m in methods) + " |")
    if "three_class" in summary:
        t = summary["three_class"]
        pc = t["per_class_mean"]
        lines += [
            "",
            f"Three-class IoU of `learned` on the {t['n']} three-class images (cross-validated): mean over images "
            f"of the mean of the three class IoUs **{t['mean_of_image_means']:.3f}** (worst image "
            f"{t['min_image_mean']:.3f}); per class sky {pc['sky']:.3f}, vegetation {pc['vegetation']:.3f}, "
            f"building {pc['building']:.3f}.",
        ]
    lines += [
        "",
        "## Per image",
        "",
        "| fold | id | source | " + " | ".join(methods) + " | 3-class (s/v/b) |",
        "|---|---|---|" + "---|" * (len(methods) + 1),
    ]
    for r in sorted(rows, key=lambda r: (r["fold"], r["id"])):
        tc = "/".join(f"{v:.2f}" for v in r["learned-3class"]) if "learned-3class" in r else ""
        lines.append(
            f"| {r['fold']} | {r['id']} | {r['source']} | "
            + " | ".join(f"{r[m]:.3f}" for m in methods)
            + f" | {tc} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
