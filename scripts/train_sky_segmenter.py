"""Train the learned three-class sky segmenter (:mod:`skyfactor.perception.sky_net`) on the shared real images.

Needs the ``train`` extra (``pip install -e '.[train]' -c constraints.txt``; PyTorch CPU). Runtime inference does
not: the script exports ONNX (read by ``cv2.dnn``) and a ``.npz`` of the same folded tensors.

Run (2 cores; keep it niced)::

    nice -n 10 .venv/bin/python scripts/train_sky_segmenter.py --cv --out benchmarks/results/sky_cv
    nice -n 10 .venv/bin/python scripts/train_sky_segmenter.py --out skyfactor/perception/models

``--cv`` trains one model per fold of :data:`FOLDS` (each without the images of its fold) and writes
``fold<k>.{onnx,npz,json}`` plus ``folds.json``; ``benchmarks/eval_sky_segmentation.py`` scores them. Without
``--cv`` it trains on all 66 images and writes ``sky_unet.{onnx,npz,json}``.

Data: ``fisheye_sky_urban`` (11, binary masks), ``fisheye_sky_train/binary`` (12, binary) and
``fisheye_sky_train/three_class`` (43; 255 sky, 128 vegetation, 0 building). Binary masks only say sky / not
sky: their not-sky pixels are trained with ``-log(1 - p_sky)``, three-class pixels with cross-entropy.

Folds: neighbouring ids are frames of one drive, so a fold is a whole stretch of drive (an id range, all
sources together). The ids 280349-280449 interleave the three sources (``fisheye_sky_urban`` frames sit between
``binary`` ones), so that stretch is one fold: the 11 evaluation images are scored by a model that saw neither
them nor their neighbours. The other folds are the three-class drives split at the large id gaps.

Augmentation for an upward fish-eye: rotation about the optical axis (any angle), mirror flips, circle
radius / centre jitter (a detected circle is a few percent off), a lower source resolution (other image sizes),
exposure, gamma, white balance, saturation, haze, Gaussian blur, sensor noise and JPEG re-compression.

Deterministic: seeded numpy / torch generators, ``torch.use_deterministic_algorithms(True)``, a fixed thread
count (``--threads``), the same order of samples; the same command reproduces the same weights on the same
machine and library versions.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

SOURCES: tuple[tuple[str, str], ...] = (
    ("fisheye_sky_urban", "binary"),
    ("fisheye_sky_train/binary", "binary"),
    ("fisheye_sky_train/three_class", "three"),
)
"""(folder under the shared real-data root, mask kind)."""

FOLDS: tuple[tuple[str, int, int], ...] = (
    ("drive-280349-280449", 280349, 280449),
    ("drive-280712-280976", 280712, 280976),
    ("drive-281224-281452", 281224, 281452),
    ("drive-281513-281759", 281513, 281759),
    ("drive-281986-282284", 281986, 282284),
)
"""Cross-validation folds: (name, first id, last id), all sources together."""

IGNORE = 255
NOT_SKY = 3  # binary masks: vegetation or building


@dataclass(frozen=True)
class Sample:
    """One labelled image."""

    ident: int
    source: str
    kind: str
    image_path: Path
    mask_path: Path


def list_samples(root: Path) -> list[Sample]:
    """All labelled images under the shared real-data ``root`` (66 when complete), sorted by id."""
    out = []
    for folder, kind in SOURCES:
        for img in sorted((root / folder / "images").glob("*.jpg")):
            mask = root / folder / "masks" / f"{img.stem}.png"
            if mask.exists():
                out.append(Sample(int(img.stem), folder, kind, img, mask))
    return sorted(out, key=lambda s: (s.ident, s.source))


def fold_of(sample: Sample) -> int:
    """Index of the :data:`FOLDS` entry holding ``sample`` (ValueError if none)."""
    for k, (_, lo, hi) in enumerate(FOLDS):
        if lo <= sample.ident <= hi:
            return k
    raise ValueError(f"image {sample.ident} ({sample.source}) is in no fold; extend FOLDS")


def labels_from_mask(mask: np.ndarray, kind: str) -> np.ndarray:
    """Training labels: 0 sky, 1 vegetation, 2 building, :data:`NOT_SKY` (binary masks), uint8."""
    if kind == "binary":
        return np.where(mask > 127, 0, NOT_SKY).astype(np.uint8)
    lab = np.full(mask.shape, 2, np.uint8)
    lab[mask >= 192] = 0
    lab[(mask >= 64) & (mask < 192)] = 1
    return lab


# ------------------------------------------------------------------------------------------- caching
CACHE_PX = 384


def load_cached(samples: list[Sample]) -> tuple[np.ndarray, np.ndarray]:
    """Images ``(N, 384, 384, 3)`` and labels ``(N, 384, 384)`` of the circles' bounding squares."""
    import cv2

    from skyfactor.perception.fisheye_circle import detect_circle
    from skyfactor.perception.sky import _work_square

    imgs, labs = [], []
    for s in samples:
        img = cv2.imread(str(s.image_path), cv2.IMREAD_COLOR)
        mask = cv2.imread(str(s.mask_path), cv2.IMREAD_GRAYSCALE)
        circ = detect_circle(img)
        work, _, _ = _work_square(img, circ, CACHE_PX)
        lab = labels_from_mask(mask, s.kind)
        lw = cv2.resize(_square_nearest(lab, circ), (CACHE_PX, CACHE_PX), interpolation=cv2.INTER_NEAREST)
        n = CACHE_PX
        yy, xx = np.ogrid[0:n, 0:n]
        c = (n - 1) / 2.0
        lw[(xx - c) ** 2 + (yy - c) ** 2 > (n / 2.0) ** 2] = IGNORE
        imgs.append(work)
        labs.append(lw)
    return np.stack(imgs), np.stack(labs)


def _square_nearest(lab: np.ndarray, circ: Any) -> np.ndarray:
    """The circle's bounding square of a label image (padded with IGNORE)."""
    r = round(circ.radius_px)
    cx, cy = round(circ.cx_px), round(circ.cy_px)
    out = np.full((2 * r, 2 * r), IGNORE, np.uint8)
    h, w = lab.shape
    x0, y0 = cx - r, cy - r
    sx0, sy0 = max(0, x0), max(0, y0)
    sx1, sy1 = min(w, x0 + 2 * r), min(h, y0 + 2 * r)
    out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = lab[sy0:sy1, sx0:sx1]
    return out


# -------------------------------------------------------------------------------------- augmentation
def augment(
    img: np.ndarray, lab: np.ndarray, n: int, rng: np.random.Generator, strength: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """One augmented ``(n, n, 3)`` uint8 image and ``(n, n)`` label map from a cached pair."""
    import cv2

    src = img.shape[0]
    ang = rng.uniform(0.0, 360.0)
    scale = n / src * rng.uniform(1.0 - 0.06 * strength, 1.0 + 0.06 * strength)
    m = cv2.getRotationMatrix2D(((src - 1) / 2.0, (src - 1) / 2.0), ang, scale)
    m[:, 2] += (n - src) / 2.0 + rng.normal(0.0, 0.015 * strength * n, 2)
    if rng.random() < 0.5:  # mirror
        m[0] = -m[0]
        m[0, 2] += n - 1
    out = cv2.warpAffine(img, m, (n, n), flags=cv2.INTER_LINEAR, borderValue=(255, 255, 255))
    lo = cv2.warpAffine(lab, m, (n, n), flags=cv2.INTER_NEAREST, borderValue=IGNORE)
    f = out.astype(np.float32)
    if rng.random() < 0.3 * strength:  # lower source resolution
        k = int(rng.uniform(0.35, 0.8) * n)
        f = cv2.resize(cv2.resize(f, (k, k), interpolation=cv2.INTER_AREA), (n, n))
    # exposure, white balance, gamma, saturation
    f *= rng.uniform(1.0 - 0.45 * strength, 1.0 + 0.5 * strength)
    f *= rng.uniform(1.0 - 0.15 * strength, 1.0 + 0.15 * strength, 3).astype(np.float32)
    f = np.clip(f, 0.0, 255.0)
    g = rng.uniform(1.0 - 0.3 * strength, 1.0 + 0.35 * strength)
    f = 255.0 * (f / 255.0) ** g
    grey = f.mean(axis=2, keepdims=True)
    f = grey + (f - grey) * rng.uniform(1.0 - 0.5 * strength, 1.0 + 0.4 * strength)
    if rng.random() < 0.3 * strength:  # haze
        f = f + rng.uniform(0.05, 0.35) * (rng.uniform(190.0, 250.0) - f)
    if rng.random() < 0.3 * strength:
        f = cv2.GaussianBlur(f, (0, 0), rng.uniform(0.4, 1.6))
    if rng.random() < 0.3 * strength:
        f = f + rng.normal(0.0, rng.uniform(1.0, 6.0), f.shape).astype(np.float32)
    u8 = np.clip(f, 0, 255).astype(np.uint8)
    if rng.random() < 0.5 * strength:
        q = int(rng.uniform(25, 95))
        ok, enc = cv2.imencode(".jpg", u8, [cv2.IMWRITE_JPEG_QUALITY, q])
        if ok:
            u8 = cv2.imdecode(enc, cv2.IMREAD_COLOR)
    return u8, lo


# ----------------------------------------------------------------------------------------------- model
def build_model(widths: tuple[int, int, int, int]) -> Any:
    """The torch network of :mod:`skyfactor.perception.sky_net` (with BatchNorm, folded at export)."""
    import torch
    from torch import nn

    def cbr(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
        return nn.Sequential(
            nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
        )

    c0, c1, c2, c3 = widths

    class UNetLite(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.e1a, self.e1b = cbr(4, c0, 2), cbr(c0, c0)
            self.e2a, self.e2b = cbr(c0, c1), cbr(c1, c1)
            self.e3a, self.e3b = cbr(c1, c2), cbr(c2, c2)
            self.ba, self.bb = cbr(c2, c3), cbr(c3, c3)
            self.d3 = cbr(c3 + c2, c2)
            self.d2 = cbr(c2 + c1, c1)
            self.d1 = cbr(c1 + c0, c0)
            self.head = nn.Conv2d(c0, 3, 1)
            self.pool = nn.MaxPool2d(2)
            self.up = nn.Upsample(scale_factor=2, mode="nearest")

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            e1 = self.e1b(self.e1a(x))
            e2 = self.e2b(self.e2a(self.pool(e1)))
            e3 = self.e3b(self.e3a(self.pool(e2)))
            b = self.bb(self.ba(self.pool(e3)))
            d3 = self.d3(torch.cat([self.up(b), e3], 1))
            d2 = self.d2(torch.cat([self.up(d3), e2], 1))
            d1 = self.d1(torch.cat([self.up(d2), e1], 1))
            return self.head(d1)

    return UNetLite()


LAYERS = ("e1a", "e1b", "e2a", "e2b", "e3a", "e3b", "ba", "bb", "d3", "d2", "d1")


def folded_params(model: Any) -> dict[str, np.ndarray]:
    """Conv weights with BatchNorm folded in: ``<layer>.w``, ``<layer>.b`` (float32)."""
    out: dict[str, np.ndarray] = {}
    for name in LAYERS:
        conv, bn = getattr(model, name)[0], getattr(model, name)[1]
        w = conv.weight.detach().double().numpy()
        g = (bn.weight / (bn.running_var + bn.eps).sqrt()).detach().double().numpy()
        beta = bn.bias.detach().double().numpy()
        mu = bn.running_mean.detach().double().numpy()
        out[f"{name}.w"] = (w * g[:, None, None, None]).astype(np.float32)
        out[f"{name}.b"] = (beta - mu * g).astype(np.float32)
    out["head.w"] = model.head.weight.detach().numpy().astype(np.float32)
    out["head.b"] = model.head.bias.detach().numpy().astype(np.float32)
    return out


def folded_model(params: dict[str, np.ndarray], widths: tuple[int, int, int, int]) -> Any:
    """A BatchNorm-free torch copy (conv + bias + ReLU) holding ``params``: what is exported to ONNX."""
    import torch
    from torch import nn

    model = build_model(widths)
    for name in LAYERS:
        seq = getattr(model, name)
        conv = seq[0]
        new = nn.Conv2d(conv.in_channels, conv.out_channels, 3, conv.stride, 1, bias=True)
        new.weight.data = torch.from_numpy(params[f"{name}.w"])
        new.bias.data = torch.from_numpy(params[f"{name}.b"])
        setattr(model, name, nn.Sequential(new, nn.ReLU()))
    model.head.weight.data = torch.from_numpy(params["head.w"])
    model.head.bias.data = torch.from_numpy(params["head.b"])
    return model.eval()


def export(model: Any, params: dict[str, np.ndarray], out_stem: Path, n: int, meta: dict[str, Any]) -> None:
    """Write ``<stem>.onnx`` (fixed ``1 x 4 x n x n`` input), ``<stem>.npz`` and ``<stem>.json``."""
    import io

    import torch

    fm = folded_model(params, tuple(meta["widths"]))
    x = torch.zeros(1, 4, n, n)
    buf = io.BytesIO()
    torch.onnx.export(
        fm, (x,), buf, input_names=["x"], output_names=["logits"], opset_version=13, dynamo=False
    )
    out_stem.parent.mkdir(parents=True, exist_ok=True)
    out_stem.with_suffix(".onnx").write_bytes(buf.getvalue())
    np.savez_compressed(out_stem.with_suffix(".npz"), **params)
    out_stem.with_suffix(".json").write_text(
        json.dumps(meta, indent=1, sort_keys=True) + "\n", encoding="utf-8"
    )
    del model


# -------------------------------------------------------------------------------------------- training
@dataclass(frozen=True)
class Recipe:
    """Training recipe (the CV chooses it; the shipped model uses the same)."""

    input_size_px: int = 160
    widths: tuple[int, int, int, int] = (8, 16, 24, 32)
    steps: int = 400
    batch: int = 8
    lr: float = 4e-3
    weight_decay: float = 1e-4
    aug_strength: float = 1.0
    dice_weight: float = 0.5
    vegetation_weight: float = 1.0
    """Cross-entropy weight of vegetation pixels (sky and building 1): vegetation is a minority class."""


def train(
    imgs: np.ndarray, labs: np.ndarray, recipe: Recipe, seed: int, log_every: int = 100
) -> tuple[Any, dict[str, np.ndarray]]:
    """Train on cached pairs; the torch model (eval mode) and its folded parameters."""
    import torch
    import torch.nn.functional as tf

    from skyfactor.perception.sky_net import network_input

    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    rng = np.random.default_rng(seed)
    n = recipe.input_size_px
    model = build_model(recipe.widths)
    opt = torch.optim.AdamW(model.parameters(), lr=recipe.lr, weight_decay=recipe.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=recipe.lr, total_steps=recipe.steps, pct_start=0.1
    )
    model.train()
    t0 = time.process_time()
    order = np.array([], int)
    for step in range(recipe.steps):
        if len(order) < recipe.batch:
            order = np.concatenate([order, rng.permutation(len(imgs))])
        idx, order = order[: recipe.batch], order[recipe.batch :]
        xs, ys = [], []
        for i in idx:
            a, b = augment(imgs[i], labs[i], n, rng, recipe.aug_strength)
            xs.append(network_input(a)[0])
            ys.append(b)
        x = torch.from_numpy(np.stack(xs))
        y = torch.from_numpy(np.stack(ys).astype(np.int64))
        logits = tf.interpolate(model(x), size=(n, n), mode="bilinear", align_corners=False)
        loss = _loss(logits, y, recipe.dice_weight, recipe.vegetation_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if log_every and (step % log_every == 0 or step == recipe.steps - 1):
            print(
                f"  step {step:5d}  loss {loss.item():.4f}  cpu {time.process_time() - t0:7.1f} s", flush=True
            )
    model.eval()
    return model, folded_params(model)


def _loss(logits: Any, y: Any, dice_weight: float, vegetation_weight: float = 1.0) -> Any:
    """Cross-entropy (three-class pixels, vegetation weighted by ``vegetation_weight``), ``-log p_sky`` /
    ``-log(1 - p_sky)`` (binary), soft sky Dice."""
    import torch

    logp = torch.log_softmax(logits, 1)
    valid = y != IGNORE
    three = valid & (y <= 2)
    binary_not = y == NOT_SKY
    yc = torch.where(three, y, torch.zeros_like(y))
    nll3 = -logp.gather(1, yc[:, None])[:, 0]
    nll_not = -torch.logsumexp(logp[:, 1:], 1)
    per = torch.where(three, nll3, torch.where(binary_not, nll_not, torch.zeros_like(nll3)))
    w = torch.where(three & (y == 1), vegetation_weight, 1.0) * valid.float()
    ce = (per * w).sum() / w.sum().clamp(min=1e-6)
    p_sky = logp[:, 0].exp()
    t_sky = (y == 0).float()
    v = valid.float()
    inter = (p_sky * t_sky * v).sum((1, 2))
    den = ((p_sky + t_sky) * v).sum((1, 2))
    dice = 1.0 - ((2 * inter + 1.0) / (den + 1.0)).mean()
    return ce + dice_weight * dice


def _commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument("--cv", action="store_true", help="train one model per fold (without it: all images)")
    parser.add_argument("--folds", default="", help="with --cv: comma-separated fold indices (default: all)")
    parser.add_argument("--seed", type=int, default=13)
    parser.add_argument("--steps", type=int, default=Recipe.steps)
    parser.add_argument("--size", type=int, default=Recipe.input_size_px, help="network input side [px]")
    parser.add_argument(
        "--widths", default=",".join(str(v) for v in Recipe.widths), help="c0,c1,c2,c3 channel widths"
    )
    parser.add_argument("--batch", type=int, default=Recipe.batch)
    parser.add_argument("--lr", type=float, default=Recipe.lr)
    parser.add_argument(
        "--vegetation-weight", type=float, default=Recipe.vegetation_weight, help="CE weight of vegetation"
    )
    parser.add_argument(
        "--threads", type=int, default=1, help="torch threads (1 is fastest on a loaded machine)"
    )
    parser.add_argument("--data", type=Path, default=None, help="shared real-data root (default: auto)")
    args = parser.parse_args()

    import torch

    from skyfactor.experiments.datasets.data_root import data_root
    from skyfactor.perception.sky_net import ARCHITECTURE, CLASS_NAMES

    torch.set_num_threads(args.threads)
    root = args.data or data_root()
    samples = list_samples(root)
    if not samples:
        raise SystemExit(f"no labelled images under {root}")
    widths = tuple(int(v) for v in args.widths.split(","))
    if len(widths) != 4:
        raise SystemExit(f"--widths needs four comma-separated integers, got {args.widths!r}")
    recipe = Recipe(
        input_size_px=args.size,
        widths=widths,  # type: ignore[arg-type]
        steps=args.steps,
        batch=args.batch,
        lr=args.lr,
        vegetation_weight=args.vegetation_weight,
    )
    t0 = time.perf_counter()
    imgs, labs = load_cached(samples)
    folds = [fold_of(s) for s in samples]
    print(f"{len(samples)} images cached in {time.perf_counter() - t0:.1f} s; recipe {recipe}")
    meta_base: dict[str, Any] = {
        "architecture": ARCHITECTURE,
        "classes": list(CLASS_NAMES),
        "input_size_px": recipe.input_size_px,
        "widths": list(recipe.widths),
        "recipe": {k: (list(v) if isinstance(v, tuple) else v) for k, v in recipe.__dict__.items()},
        "seed": args.seed,
        "commit": _commit(),
        "torch": torch.__version__,
        "script": "scripts/train_sky_segmenter.py",
    }
    if args.cv:
        chosen = [int(v) for v in args.folds.split(",")] if args.folds else list(range(len(FOLDS)))
        manifest = {
            "folds": [
                {
                    "name": name,
                    "first_id": lo,
                    "last_id": hi,
                    "images": [
                        {"id": s.ident, "source": s.source}
                        for s, f in zip(samples, folds, strict=True)
                        if f == k
                    ],
                }
                for k, (name, lo, hi) in enumerate(FOLDS)
            ],
            "recipe": meta_base["recipe"],
            "seed": args.seed,
        }
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "folds.json").write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        for k in chosen:
            train_idx = np.array([i for i, f in enumerate(folds) if f != k])
            print(
                f"fold {k} ({FOLDS[k][0]}): train {len(train_idx)}, held out {len(samples) - len(train_idx)}"
            )
            t1 = time.process_time()
            model, params = train(imgs[train_idx], labs[train_idx], recipe, args.seed + k)
            meta = dict(
                meta_base,
                trained_on=[samples[i].ident for i in train_idx],
                fold=k,
                train_cpu_s=round(time.process_time() - t1, 1),
            )
            export(model, params, args.out / f"fold{k}", recipe.input_size_px, meta)
    else:
        t1 = time.process_time()
        model, params = train(imgs, labs, recipe, args.seed)
        meta = dict(
            meta_base, trained_on=[s.ident for s in samples], train_cpu_s=round(time.process_time() - t1, 1)
        )
        export(model, params, args.out / "sky_unet", recipe.input_size_px, meta)
    print(f"done in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
