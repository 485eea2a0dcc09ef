"""The training loss of ``scripts/train_sky_segmenter.py`` (needs the ``train`` extra: skipped without torch)."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="the train extra (PyTorch) is not installed")

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "train_sky_segmenter.py"


@pytest.fixture(scope="module")
def trainer() -> ModuleType:
    spec = importlib.util.spec_from_file_location("train_sky_segmenter", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["train_sky_segmenter"] = mod
    spec.loader.exec_module(mod)
    return mod


def _labels(trainer: ModuleType) -> torch.Tensor:
    """(1, 4, 4) labels: a row each of sky, vegetation, building and binary not-sky / ignored."""
    y = np.array(
        [[0, 0, 0, 0], [1, 1, 1, 1], [2, 2, 2, 2], [trainer.NOT_SKY] * 2 + [trainer.IGNORE] * 2], np.int64
    )
    return torch.from_numpy(y[None])


def _logits(correct_rows: tuple[int, ...], y: torch.Tensor) -> torch.Tensor:
    """Logits 4 for the true class on ``correct_rows`` and 4 for the wrong class elsewhere (rows 0-2)."""
    z = torch.zeros(1, 3, 4, 4)
    for row in range(3):
        cls = int(y[0, row, 0]) if row in correct_rows else (int(y[0, row, 0]) + 1) % 3
        z[0, cls, row] = 4.0
    z[0, 1:, 3] = 4.0  # binary not-sky row: vegetation / building
    return z


def test_uniform_prediction_costs_log3_whatever_the_vegetation_weight(trainer: ModuleType) -> None:
    y = _labels(trainer)
    y[0, 3] = trainer.IGNORE
    for w in (1.0, 2.0, 5.0):
        loss = trainer._loss(torch.zeros(1, 3, 4, 4), y, 0.0, w)
        assert float(loss) == pytest.approx(math.log(3.0), rel=1e-6)


def test_vegetation_weight_scales_vegetation_errors_only(trainer: ModuleType) -> None:
    y = _labels(trainer)
    veg_wrong = _logits((0, 2), y)
    sky_wrong = _logits((1, 2), y)
    l1, l3 = (float(trainer._loss(veg_wrong, y, 0.0, w)) for w in (1.0, 3.0))
    assert l3 > 1.5 * l1  # the wrong vegetation row weighs three times as much
    s1, s3 = (float(trainer._loss(sky_wrong, y, 0.0, w)) for w in (1.0, 3.0))
    assert s3 < s1  # a sky error is diluted by the heavier (correct) vegetation pixels


def test_ignored_pixels_do_not_count(trainer: ModuleType) -> None:
    y = _labels(trainer)
    z = _logits((0, 1, 2), y)
    z2 = z.clone()
    z2[0, :, 3, 2:] = torch.tensor([9.0, -9.0, -9.0])[:, None]  # anything on the ignored pixels
    assert float(trainer._loss(z, y, 0.5, 2.0)) == pytest.approx(float(trainer._loss(z2, y, 0.5, 2.0)))
