"""``skyfactor sky-mask IMAGE... --out DIR``: a PNG mask and an overlay PNG per fish-eye image.

Masks follow the datasets' convention: 255 sky, 128 vegetation (``--classes 3``), 0 building / not sky and
outside the fish-eye circle. ``DIR/<stem>.png`` is the mask, ``DIR/<stem>_overlay.png`` the image with the
classes tinted (sky blue, vegetation green, building red; the circle drawn).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ...errors import InputFileError, SkyfactorError
from .args import float_in, int_in

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``sky-mask`` command."""
    parser.add_argument("images", nargs="+", metavar="IMAGE", help="fish-eye images (JPEG, PNG, ...)")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the PNG masks")
    parser.add_argument(
        "--method",
        choices=["learned", "default", "paper"],
        default="learned",
        help="segmentation method: learned (three-class network, default), default (logistic), paper",
    )
    parser.add_argument(
        "--classes",
        type=int,
        choices=[2, 3],
        default=2,
        help="2: sky / not sky; 3: sky / vegetation / building (needs --method learned) (default: %(default)s)",
    )
    parser.add_argument(
        "--circle-radius",
        type=float_in(0.0, 100_000.0, "px", lo_open=True),
        default=None,
        metavar="PX",
        help="fish-eye circle radius [px], centred in the frame (default: detect it)",
    )
    parser.add_argument(
        "--work-size",
        type=int_in(16, 4096, "px"),
        default=256,
        metavar="PX",
        help="work resolution of the default (logistic) method, 16..4096 (default: %(default)s); the learned "
        "network runs at its own 160 px",
    )


def run(args: argparse.Namespace) -> int:
    """Write ``DIR/<stem>.png`` and ``DIR/<stem>_overlay.png`` per image; report unreadable images and carry
    on (exit 1 if any failed)."""
    import cv2
    import numpy as np

    from ...perception.image_io import load_image
    from ...perception.overlay import class_overlay
    from ...perception.sky import segment_sky, segment_sky_learned, segment_sky_paper
    from ...perception.sky_models import SkySettings
    from ..results.outputs import OutputPathError, atomic_write_bytes, check_output_folder, refuse_clobbering

    if args.classes == 3 and args.method != "learned":
        raise SkyfactorError(
            f"--classes 3: the {args.method} method tells only sky from not sky; use --method learned"
        )
    out: Path = check_output_folder(args.out, "--out")
    targets = [out / f"{Path(name).stem}.png" for name in args.images]
    overlays = [out / f"{Path(name).stem}_overlay.png" for name in args.images]
    first: dict[str, str] = {}
    for name, target in zip(args.images, targets, strict=True):
        if (key := os.path.realpath(target)) in first:
            raise OutputPathError(
                target,
                f"--out: the masks of {first[key]} and {name} would both be written here (same file stem); "
                "rename one of the images or give them in separate runs",
            )
        first[key] = name
    taken = {os.path.realpath(t) for t in targets}
    for name, target in zip(args.images, overlays, strict=True):
        if os.path.realpath(target) in taken:
            raise OutputPathError(
                target,
                f"--out: the overlay of {name} would overwrite another image's mask (an image is named "
                "<stem>_overlay); rename it or give it in a separate run",
            )
    outputs = [("--out", t) for t in targets] + [("--out", t) for t in overlays]
    refuse_clobbering(outputs, args.images)  # the folder is made by the first mask
    settings = SkySettings(work_size_px=args.work_size)
    failed = 0
    for name in args.images:
        path = Path(name)
        try:
            if not path.is_file():
                what = "is a folder, not an image" if path.is_dir() else "no such file; check the path"
                raise InputFileError(path, what)
            img = load_image(path)
            note = ""
            if args.method == "paper":
                mask = segment_sky_paper(img, circle=args.circle_radius)
                circle = None
            else:
                if args.method == "learned":
                    seg = segment_sky_learned(img, circle=args.circle_radius)
                else:
                    seg = segment_sky(img, settings, circle=args.circle_radius)
                mask = seg.class_mask if args.classes == 3 else seg.mask
                circle = seg.circle
                note = "" if seg.valid else f" invalid: {seg.reason}"
                note += "".join(f" ({n})" for n in seg.notes)
            target = out / f"{path.stem}.png"
            overlay_target = out / f"{path.stem}_overlay.png"
            for dest, picture in ((target, mask), (overlay_target, class_overlay(img, mask, circle))):
                encoded, png = cv2.imencode(".png", picture)
                if not encoded:
                    raise SkyfactorError(f"{dest}: cannot encode the image as PNG")
                atomic_write_bytes(dest, png.tobytes())  # a temporary file renamed when complete
        except SkyfactorError as exc:
            failed += 1
            print(f"{path}: FAILED: {exc}", file=sys.stderr)
            continue
        sky_pct = 100.0 * float(np.count_nonzero(mask == 255)) / mask.size
        veg = (
            f"  vegetation {100.0 * float(np.count_nonzero(mask == 128)) / mask.size:.1f}%"
            if args.classes == 3
            else ""
        )
        print(
            f"{path} -> {target}  {mask.shape[1]}x{mask.shape[0]}  sky {sky_pct:.1f}%{veg}  {args.method}{note}"
        )
    return 1 if failed else 0
