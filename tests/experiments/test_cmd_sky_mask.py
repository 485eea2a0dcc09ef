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
