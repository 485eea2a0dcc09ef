"""``skyfactor sky-mask IMAGE... --out DIR``: one PNG sky mask (255 = sky) per fish-eye image."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import SkyfactorError

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``sky-mask`` command."""
    parser.add_argument("images", nargs="+", metavar="IMAGE", help="fish-eye images (JPEG, PNG, ...)")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="folder for the PNG masks")
    parser.add_argument(
        "--method", choices=["default", "paper"], default="default", help="segmentation method"
    )
    parser.add_argument(
        "--circle-radius",
        type=float,
        default=None,
        metavar="PX",
        help="fish-eye circle radius [px], centred in the frame (default: detect it)",
    )
    parser.add_argument(
        "--work-size", type=int, default=256, metavar="PX", help="work resolution of the default method"
    )


def run(args: argparse.Namespace) -> int:
    """Write ``DIR/<stem>.png`` per image; report unreadable images and carry on (exit 1 if any failed)."""
    import cv2
    import numpy as np

    from ..perception.sky import SkySettings, load_image, segment_sky, segment_sky_paper

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    settings = SkySettings(work_size_px=args.work_size)
    failed = 0
    for name in args.images:
        path = Path(name)
        try:
            img = load_image(path)
            if args.method == "paper":
                mask = segment_sky_paper(img, circle=args.circle_radius)
                note = ""
            else:
                seg = segment_sky(img, settings, circle=args.circle_radius)
                mask = seg.mask
                note = "" if seg.valid else f" invalid: {seg.reason}"
                note += "".join(f" ({n})" for n in seg.notes)
            target = out / f"{path.stem}.png"
            if not cv2.imwrite(str(target), mask):
                raise SkyfactorError(f"{target}: cannot write the mask; check the folder is writable")
        except SkyfactorError as exc:
            failed += 1
            print(f"{path}: FAILED: {exc}", file=sys.stderr)
            continue
        sky_pct = 100.0 * float(np.count_nonzero(mask)) / mask.size
        print(f"{path} -> {target}  {mask.shape[1]}x{mask.shape[0]}  sky {sky_pct:.1f}%  {args.method}{note}")
    return 1 if failed else 0
