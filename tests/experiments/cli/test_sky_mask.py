"""The ``skyfactor sky-mask`` command, run through the CLI entry point."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from skyfactor.experiments.cli import main


def _write_drawn(path: Path) -> None:
    import cv2

    n = 300
    yy, xx = np.mgrid[0:n, 0:n]
    inside = np.hypot(xx - 149.5, yy - 149.5) <= 150
    img = np.full((n, n, 3), 255, np.uint8)
    img[inside] = (230, 200, 170)
    img[inside & (xx < 100)] = (60, 70, 80)
    cv2.imwrite(str(path), img)


@pytest.mark.parametrize("method", ["default", "paper"])
def test_sky_mask_writes_masks_and_reports_failures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], method: str
) -> None:
    import cv2

    good = tmp_path / "frame_001.jpg"
    _write_drawn(good)
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"garbage")
    out = tmp_path / "masks"
    rc = main(["sky-mask", str(good), str(bad), "--out", str(out), "--method", method])
    assert rc == 1
    captured = capsys.readouterr()
    assert "broken.png: FAILED:" in captured.err and "cannot decode the image" in captured.err
    assert "frame_001.jpg ->" in captured.out and "sky " in captured.out
    mask = cv2.imread(str(out / "frame_001.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (300, 300) and mask.dtype == np.uint8
    assert set(np.unique(mask)) <= {0, 255}
    assert mask[150, 220] == 255 and mask[150, 40] == 0 and mask[2, 2] == 0
    assert not (out / "broken.png").exists()


def test_sky_mask_all_good_returns_zero(tmp_path: Path) -> None:
    good = tmp_path / "a.png"
    _write_drawn(good)
    assert main(["sky-mask", str(good), "--out", str(tmp_path / "o"), "--circle-radius", "150"]) == 0
    assert (tmp_path / "o" / "a.png").exists()


def test_sky_mask_skips_each_bad_image_and_processes_the_others(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Odd inputs among good ones: each bad one is named on stderr and skipped, the exit code is 1 at the end."""
    import struct

    import cv2

    good = [tmp_path / "g1.jpg", tmp_path / "g2.png", tmp_path / "g3_grey.png", tmp_path / "g4_rgba.png"]
    _write_drawn(good[0])
    _write_drawn(good[1])
    img = cv2.imread(str(good[1]))
    cv2.imwrite(str(good[2]), cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
    cv2.imwrite(str(good[3]), cv2.cvtColor(img, cv2.COLOR_BGR2BGRA))
    jpeg = good[0].read_bytes()
    bad = {
        "b_empty.jpg": b"",
        "b_text.jpg": b"hello\n",
        "b_cut.jpg": jpeg[: len(jpeg) // 2],
        "b_1x1.png": cv2.imencode(".png", np.zeros((1, 1, 3), np.uint8))[1].tobytes(),
        "b_1xN.png": cv2.imencode(".png", np.zeros((1, 400, 3), np.uint8))[1].tobytes(),
    }
    b = bytearray(jpeg)
    i = b.find(b"\xff\xc0")
    b[i + 5 : i + 9] = struct.pack(">HH", 20000, 20000)
    bad["b_huge.jpg"] = bytes(b)
    for name, data in bad.items():
        (tmp_path / name).write_bytes(data)
    order = [good[0], *(tmp_path / n for n in bad), *good[1:]]
    out = tmp_path / "masks"
    rc = main(["sky-mask", *map(str, order), "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 1
    failed = [ln for ln in cap.err.splitlines() if ": FAILED: " in ln]
    assert sorted(Path(ln.split(": FAILED: ")[0]).name for ln in failed) == sorted(bad)
    assert "Traceback" not in cap.err and "cv2.error" not in cap.err
    assert "b_huge.jpg: the header declares 20000 x 20000" in cap.err
    assert "b_1xN.png: FAILED: the image is too small to segment (400 x 1 px" in cap.err
    for g in good:
        mask = cv2.imread(str(out / f"{g.stem}.png"), cv2.IMREAD_UNCHANGED)
        assert mask is not None and mask.shape == (300, 300), g
    want = [f"{g.stem}.png" for g in good] + [f"{g.stem}_overlay.png" for g in good]
    assert sorted(p.name for p in out.iterdir()) == sorted(want)


def test_sky_mask_three_classes_and_overlay(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import cv2

    good = tmp_path / "frame.jpg"
    _write_drawn(good)
    out = tmp_path / "m3"
    assert main(["sky-mask", str(good), "--out", str(out), "--classes", "3"]) == 0
    assert "vegetation " in capsys.readouterr().out
    mask = cv2.imread(str(out / "frame.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (300, 300) and set(np.unique(mask)) <= {0, 128, 255}
    assert mask[2, 2] == 0 and mask[150, 220] == 255  # outside the circle; open sky
    overlay = cv2.imread(str(out / "frame_overlay.png"), cv2.IMREAD_UNCHANGED)
    assert overlay.shape == (300, 300, 3)
    src = cv2.imread(str(good))
    assert np.array_equal(overlay[2, 2], src[2, 2])  # outside the circle untouched
    assert int(overlay[150, 220, 0]) - int(overlay[150, 220, 2]) > int(src[150, 220, 0]) - int(
        src[150, 220, 2]
    )


def test_sky_mask_three_classes_need_the_learned_method(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "frame.jpg"
    _write_drawn(good)
    rc = main(["sky-mask", str(good), "--out", str(tmp_path / "m"), "--classes", "3", "--method", "paper"])
    assert rc == 1
    assert (
        "--classes 3: the paper method tells only sky from not sky; use --method learned"
        in capsys.readouterr().err
    )
    assert not (tmp_path / "m").exists()
