"""Tests of the learned three-class sky segmenter (:mod:`skyfactor.perception.sky_net`, ``segment_sky_learned``)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from skyfactor.errors import InputFileError
from skyfactor.perception import sky_net
from skyfactor.perception.fisheye_circle import NO_CIRCLE_NOTE
from skyfactor.perception.sky import (
    FisheyeCircle,
    SkyClass,
    SkyImageError,
    SkyMethod,
    SkySettings,
    class_iou,
    segment,
    segment_sky,
    segment_sky_learned,
    sky_iou,
    sky_settings_for,
)

DrawnSky = Callable[..., tuple[np.ndarray, np.ndarray]]

CIRCLE_926 = FisheyeCircle.centred(926, 926, 462.0)
CIRCLE_600 = FisheyeCircle.centred(600, 600, 295.0)


def test_packaged_network_loads_with_its_provenance() -> None:
    net = sky_net.load_network()
    assert net.spec.input_size_px % 16 == 0 and net.spec.input_size_px >= 128
    assert net.meta["architecture"] == sky_net.ARCHITECTURE
    assert net.meta["classes"] == list(sky_net.CLASS_NAMES)
    assert len(net.meta["trained_on"]) == 66 and net.meta["seed"] == 13
    models = Path(sky_net.__file__).parent / "models"
    assert (models / "sky_unet.onnx").stat().st_size < 3_000_000
    card = (models / "MODEL_CARD.md").read_text(encoding="utf-8")
    assert "research" in card and "scripts/train_sky_segmenter.py" in card


def test_onnx_inference_matches_the_numpy_reference_on_a_small_input() -> None:
    net = sky_net.load_network()
    x = np.random.default_rng(5).normal(0.0, 0.5, (1, 4, 48, 48)).astype(np.float32)
    ref = sky_net.numpy_forward(net.params, x)
    out = net.logits(x)
    assert out.shape == ref.shape == (3, 24, 24)
    assert np.abs(out - ref).max() < 1e-3 * (1.0 + np.abs(ref).max())
    # and at the network's own size, on a real input
    n = net.spec.input_size_px
    work = np.full((n, n, 3), 180, np.uint8)
    work[: n // 2] = (120, 160, 90)
    xi = sky_net.network_input(work)
    assert np.allclose(net.logits(xi), sky_net.numpy_forward(net.params, xi), atol=1e-3)


def test_network_input_normalises_exposure_and_blanks_outside_the_circle() -> None:
    n = 64
    rng = np.random.default_rng(0)
    work = rng.integers(0, 120, (n, n, 3), dtype=np.uint8)
    a, b = sky_net.network_input(work), sky_net.network_input((work // 2).astype(np.uint8))
    assert a.shape == (1, 4, n, n) and a.dtype == np.float32
    inside = a[0, 3] <= 0.95
    assert np.abs(a[0, :3][:, inside] - b[0, :3][:, inside]).mean() < 0.03  # half the exposure, same input
    assert np.all(a[0, :3][:, a[0, 3] > 1.0] == 0.0)
    assert a[0, 3].min() < 0.05 and a[0, 3, 0, 0] > 1.3


def test_class_map_api_of_the_learned_method(drawn_sky: DrawnSky) -> None:
    img, truth = drawn_sky()
    seg = segment_sky_learned(img)
    assert seg.method is SkyMethod.LEARNED and seg.valid and seg.vegetation_known
    n = sky_net.load_network().spec.input_size_px
    probs = seg.class_probabilities_work
    assert probs.shape == (n, n, 3) and seg.class_map_work.shape == (n, n)
    assert np.allclose(probs.sum(axis=2), 1.0, atol=1e-5)
    assert set(np.unique(seg.class_map_work)) <= {0, 1, 2}
    assert seg.vegetation_prob_work is not None and seg.vegetation_prob_work.shape == (n, n)
    # the sky class, its logit and the binary mask agree
    assert np.array_equal(seg.class_map_work == SkyClass.SKY, seg.mask_work > 0)
    cm = seg.class_mask
    assert cm.shape == truth.shape and set(np.unique(cm)) <= {0, 128, 255}
    assert np.array_equal(cm == 255, seg.mask == 255)
    assert np.all(cm[~seg.circle.mask(600, 600)] == 0)
    assert sky_iou(seg.mask, truth, CIRCLE_600) > 0.85  # a drawn image the network never saw
    assert np.array_equal(segment(img, "learned"), cm)


def test_binary_methods_report_no_vegetation(drawn_sky: DrawnSky) -> None:
    img, _ = drawn_sky()
    seg = segment_sky(img)
    assert not seg.vegetation_known and seg.vegetation_prob_work is None
    p = seg.class_probabilities_work
    assert np.allclose(p[:, :, 0], seg.prob_sky_work) and np.all(p[:, :, 1] == 0.0)
    assert set(np.unique(seg.class_map_work)) <= {int(SkyClass.SKY), int(SkyClass.BUILDING)}
    assert np.array_equal(seg.class_mask, seg.mask)


def test_learned_model_is_selected_by_name(drawn_sky: DrawnSky) -> None:
    st = sky_settings_for("learned")
    assert st.network == sky_net.DEFAULT_NETWORK
    img, _ = drawn_sky(320)
    assert segment_sky(img, st).method is SkyMethod.LEARNED
    assert segment_sky(img, SkySettings()).method is SkyMethod.DEFAULT
    assert [c.mask_value for c in SkyClass] == [255, 128, 0]


def test_greyscale_dark_and_circle_less_images(drawn_sky: DrawnSky) -> None:
    import cv2

    img, truth = drawn_sky()
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    seg = segment_sky_learned(grey)
    assert "greyscale input: no colour cues" in seg.notes and seg.valid
    assert sky_iou(seg.mask, truth, CIRCLE_600) > 0.6
    dark = segment_sky_learned(np.full((300, 300, 3), 3, np.uint8))
    assert not dark.valid and dark.reason == "too_dark" and not dark.class_mask.any()
    plain = segment_sky_learned(np.random.default_rng(1).integers(60, 200, (200, 260, 3), dtype=np.uint8))
    assert NO_CIRCLE_NOTE in plain.notes
    assert plain.circle == FisheyeCircle.centred(200, 260)
    with pytest.raises(SkyImageError, match=r"too small to segment \(8 x 8 px"):
        segment_sky_learned(np.zeros((8, 8, 3), np.uint8))


def test_missing_network_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"fold9\.json: missing: a sky network needs"):
        sky_net.load_network_file(tmp_path / "fold9")
    with pytest.raises(SkyImageError, match=r"sky network 'nope' is not installed"):
        sky_net.load_network("nope")
    net = sky_net.load_network()
    for ext, data in ((".onnx", net.onnx_bytes), (".json", json.dumps(dict(net.meta, architecture="x")))):
        target = tmp_path / f"other{ext}"
        target.write_bytes(data) if isinstance(data, bytes) else target.write_text(data)
    np.savez(tmp_path / "other.npz", **net.params)
    with pytest.raises(SkyImageError, match=r"architecture 'x'; this skyfactor reads 'unet-lite-v1'"):
        sky_net.load_network_file(tmp_path / "other")


def test_sky_and_class_iou_read_vegetation_as_not_sky() -> None:
    truth = np.zeros((40, 40), np.uint8)
    truth[:, :20] = 255
    truth[:, 20:30] = 128
    pred = truth.copy()
    pred[:, 20:30] = 255  # vegetation called sky
    circle = FisheyeCircle.centred(40, 40, 100.0)  # covers the frame
    assert sky_iou(truth, truth, circle) == 1.0
    assert sky_iou(pred, truth, circle) == pytest.approx(20 / 30)
    s, v, b = class_iou(pred, truth, circle)
    assert (s, v, b) == (pytest.approx(20 / 30), 0.0, 1.0)
    with pytest.raises(SkyImageError, match="mask shapes differ"):
        class_iou(pred, truth[:10], circle)


def test_shipped_model_on_two_shared_images(shared_real: Path) -> None:
    """A smoke floor, not a generalisation figure: the shipped model was trained on all 66 shared images (the
    cross-validated figures are in ``benchmarks/results/sky_cv.md``)."""
    import cv2

    cases = [
        ("fisheye_sky_urban", "280399"),
        ("fisheye_sky_train/three_class", "281307"),
    ]
    for folder, ident in cases:
        img_path = shared_real / folder / "images" / f"{ident}.jpg"
        if not img_path.exists():
            pytest.skip(f"shared real sky images not found at {img_path.parent}")
        img = cv2.imread(str(img_path))
        truth = cv2.imread(str(shared_real / folder / "masks" / f"{ident}.png"), cv2.IMREAD_GRAYSCALE)
        seg = segment_sky_learned(img)
        assert sky_iou(seg.mask, truth, CIRCLE_926) > 0.9, ident
        if "three_class" in folder:
            assert np.mean(class_iou(seg.class_mask, truth, CIRCLE_926)) > 0.75
