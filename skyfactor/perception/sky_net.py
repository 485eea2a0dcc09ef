"""The learned three-class sky segmenter (sky / vegetation / building): input preparation and inference.

The network is a small U-Net (:data:`ARCHITECTURE`) trained by ``scripts/train_sky_segmenter.py`` on the
shared real fish-eye images; its weights ship in :mod:`skyfactor.perception.models` twice, as ONNX (run by
OpenCV's ``cv2.dnn``, the runtime path) and as a ``.npz`` of the same tensors (read by
:func:`numpy_forward`, the reference implementation the ONNX export is tested against). No PyTorch, no
download at run time. ``models/MODEL_CARD.md`` states the training data, their research-only terms and the
cross-validated figures.

Topology (``c0..c3`` the widths of :class:`SkyNetSpec`; every ``conv`` is 3 x 3, padding 1, followed by ReLU;
BatchNorm is folded into the convolutions at export)::

    x (4, n, n) -> e1 = conv(c0, stride 2) -> conv(c0)            (n/2)
    e2 = maxpool2 -> conv(c1) -> conv(c1)                           (n/4)
    e3 = maxpool2 -> conv(c2) -> conv(c2)                           (n/8)
    b  = maxpool2 -> conv(c3) -> conv(c3)                           (n/16)
    d3 = conv(c2)[up2(b), e3];  d2 = conv(c1)[up2(d3), e2];  d1 = conv(c0)[up2(d2), e1]
    logits (3, n/2, n/2) = conv1x1(d1)    (up2: nearest-neighbour x 2; [a, b]: channel concatenation)

The logits are upsampled bilinearly (pixel centres, ``align_corners=False``) to the ``n x n`` work square.
The four input channels are made by :func:`network_input` from the circle's bounding square at ``n x n``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputFileError
from .image_io import SkyImageError

__all__ = [
    "ARCHITECTURE",
    "CLASS_NAMES",
    "DEFAULT_NETWORK",
    "SkyNetSpec",
    "SkyNetwork",
    "load_network",
    "load_network_file",
    "network_input",
    "numpy_forward",
]

F32Array = npt.NDArray[np.float32]
UInt8Array = npt.NDArray[np.uint8]

ARCHITECTURE = "unet-lite-v1"
"""Name of the topology in the module docstring; a model file of another architecture is refused."""
CLASS_NAMES: tuple[str, ...] = ("sky", "vegetation", "building")
"""Output channels of the network, in order."""
DEFAULT_NETWORK = "sky_unet"
"""The packaged network (``skyfactor/perception/models/sky_unet.{onnx,npz,json}``)."""

EXPOSURE_PERCENTILE = 95.0
"""Grey percentile inside the circle that :func:`network_input` maps to :data:`EXPOSURE_TARGET`."""
EXPOSURE_TARGET = 0.8
"""Target of the exposure normalisation (of 1.0)."""
GAIN_RANGE = (0.5, 4.0)
"""Bounds of the exposure gain (a nearly black or saturated image is not stretched without limit)."""


@dataclass(frozen=True)
class SkyNetSpec:
    """Shape of a :data:`ARCHITECTURE` network."""

    input_size_px: int = 160
    """Side ``n`` [px] of the square work image the network reads (the circle's bounding square)."""
    widths: tuple[int, int, int, int] = (8, 16, 24, 32)
    """Channels ``c0..c3`` of the four levels."""


def network_input(work_bgr: UInt8Array) -> F32Array:
    """``(1, 4, n, n)`` float32 network input from the ``(n, n, 3)`` BGR work square of the circle.

    Channels: B, G, R scaled so that the 95th grey percentile inside the circle becomes 0.8 (gain clipped to
    :data:`GAIN_RANGE`), clipped to [0, 1.5], minus 0.5; and the radius (0 at the centre, 1 on the circle).
    Outside the circle the colour channels are 0. Training and inference both use this function.
    """
    n = work_bgr.shape[0]
    yy, xx = np.ogrid[0:n, 0:n]
    c = (n - 1) / 2.0
    rr = (np.sqrt((xx - c) ** 2 + (yy - c) ** 2) / (n / 2.0)).astype(np.float32)
    inside = rr <= 1.0
    f = work_bgr.astype(np.float32) * np.float32(1.0 / 255.0)
    grey = 0.114 * f[:, :, 0] + 0.587 * f[:, :, 1] + 0.299 * f[:, :, 2]
    sel = grey[rr <= 0.95]
    ref = float(np.percentile(sel, EXPOSURE_PERCENTILE)) if sel.size else 1.0
    gain = float(np.clip(EXPOSURE_TARGET / max(ref, 1e-3), *GAIN_RANGE))
    x = np.clip(f * np.float32(gain), 0.0, 1.5) - np.float32(0.5)
    x[~inside] = 0.0
    out = np.empty((1, 4, n, n), np.float32)
    out[0, :3] = np.moveaxis(x, 2, 0)
    out[0, 3] = rr
    return out


# ------------------------------------------------------------------------------------ numpy reference
def _conv(x: F32Array, w: F32Array, b: F32Array, stride: int = 1) -> F32Array:
    """``(C_out, H', W')`` convolution of ``(C_in, H, W)`` with ``w (C_out, C_in, k, k)``, zero padding k//2."""
    k = w.shape[2]
    p = k // 2
    xp = np.pad(x, ((0, 0), (p, p), (p, p))) if p else x
    win = np.lib.stride_tricks.sliding_window_view(xp, (k, k), axis=(1, 2))[:, ::stride, ::stride]
    out = np.tensordot(w, win, axes=([1, 2, 3], [0, 3, 4]))
    return np.asarray(out + b[:, None, None], np.float32)


def _relu(x: F32Array) -> F32Array:
    return np.maximum(x, np.float32(0.0))


def _pool(x: F32Array) -> F32Array:
    c, h, w = x.shape
    return np.asarray(x[:, : h // 2 * 2, : w // 2 * 2].reshape(c, h // 2, 2, w // 2, 2).max(axis=(2, 4)))


def _up(x: F32Array) -> F32Array:
    return np.asarray(x.repeat(2, axis=1).repeat(2, axis=2))


def numpy_forward(params: dict[str, F32Array], x: F32Array) -> F32Array:
    """The network in numpy: ``(3, n/2, n/2)`` logits of a ``(1, 4, n, n)`` input (``n`` divisible by 16).

    ``params`` holds ``<layer>.w`` / ``<layer>.b`` for the layers ``e1a e1b e2a e2b e3a e3b ba bb d3 d2 d1
    head`` (BatchNorm folded), as in the packaged ``.npz``.
    """

    def cv(name: str, t: F32Array, stride: int = 1) -> F32Array:
        return _relu(_conv(t, params[f"{name}.w"], params[f"{name}.b"], stride))

    t = np.asarray(x[0], np.float32)
    e1 = cv("e1b", cv("e1a", t, 2))
    e2 = cv("e2b", cv("e2a", _pool(e1)))
    e3 = cv("e3b", cv("e3a", _pool(e2)))
    b = cv("bb", cv("ba", _pool(e3)))
    d3 = cv("d3", np.concatenate([_up(b), e3]))
    d2 = cv("d2", np.concatenate([_up(d3), e2]))
    d1 = cv("d1", np.concatenate([_up(d2), e1]))
    return _conv(d1, params["head.w"], params["head.b"])


# ---------------------------------------------------------------------------------------- packaged net
@dataclass(frozen=True)
class SkyNetwork:
    """A loaded network: its OpenCV net, the numpy parameters and the model's metadata."""

    name: str
    """Model name (file stem in :mod:`skyfactor.perception.models`)."""
    spec: SkyNetSpec
    """Its shape (input size, widths)."""
    params: dict[str, F32Array]
    """Folded parameters for :func:`numpy_forward`."""
    meta: dict[str, Any]
    """The ``.json`` metadata (training recipe, data, commit, figures)."""
    onnx_bytes: bytes
    """The ONNX model."""

    def logits(self, x: F32Array) -> F32Array:
        """``(3, n/2, n/2)`` float32 logits of a :func:`network_input` array, by ``cv2.dnn``."""
        net = _dnn(self.name, self.onnx_bytes)
        net.setInput(np.ascontiguousarray(x, np.float32))
        out = np.asarray(net.forward(), np.float32)
        return np.asarray(out[0])


@lru_cache(maxsize=4)
def _dnn(name: str, onnx_bytes: bytes) -> Any:
    import cv2

    net = cv2.dnn.readNetFromONNX(np.frombuffer(onnx_bytes, np.uint8))
    del name
    return net


@lru_cache(maxsize=4)
def load_network(name: str = DEFAULT_NETWORK) -> SkyNetwork:
    """The packaged network ``name`` (``models/<name>.onnx`` with its ``.npz`` and ``.json``).

    Raises :class:`SkyImageError` when the files are missing (a broken install) or of another architecture.
    """
    base = resources.files("skyfactor.perception.models")
    try:
        return _read(
            name, base.joinpath(f"{name}.json"), base.joinpath(f"{name}.onnx"), base.joinpath(f"{name}.npz")
        )
    except (FileNotFoundError, OSError) as exc:
        raise SkyImageError(
            f"the sky network {name!r} is not installed (skyfactor/perception/models/{name}.*: {exc}); "
            "reinstall skyfactor or choose another sky model"
        ) from None


def load_network_file(stem: str | Path) -> SkyNetwork:
    """A network from ``<stem>.onnx``, ``<stem>.npz`` and ``<stem>.json`` (e.g. a cross-validation fold).

    Raises :class:`~skyfactor.errors.InputFileError` naming a missing or unreadable file.
    """
    p = Path(stem)
    files = [p.with_suffix(ext) for ext in (".json", ".onnx", ".npz")]
    for f in files:
        if not f.is_file():
            raise InputFileError(f, "missing: a sky network needs <stem>.json, <stem>.onnx and <stem>.npz")
    try:
        return _read(p.stem, *files)
    except (OSError, ValueError, KeyError) as exc:
        raise InputFileError(p.with_suffix(".json"), f"cannot read the sky network ({exc})") from None


def _read(name: str, meta_file: Any, onnx_file: Any, npz_file: Any) -> SkyNetwork:
    meta = json.loads(meta_file.read_text(encoding="utf-8"))
    onnx_bytes = onnx_file.read_bytes()
    with npz_file.open("rb") as fh:
        npz = np.load(fh)
        params = {k: np.asarray(npz[k], np.float32) for k in npz.files}
    if meta.get("architecture") != ARCHITECTURE:
        raise SkyImageError(
            f"sky network {name!r} has architecture {meta.get('architecture')!r}; this skyfactor reads "
            f"{ARCHITECTURE!r}"
        )
    spec = SkyNetSpec(int(meta["input_size_px"]), tuple(int(v) for v in meta["widths"]))  # type: ignore[arg-type]
    return SkyNetwork(name, spec, params, meta, onnx_bytes)
