"""The perception stage: per measurement record, the camera's class and the LiDAR's reflection delay.

:func:`run_perception` takes the reference positions, and for every epoch with a sensor frame

1. classifies the records in view with the sky camera (:func:`skyfactor.perception.visibility.
   classify_satellites`) at the AHRS heading with its bias removed (:mod:`.heading`);
2. estimates the reflection delay of the NLOS ones from the LiDAR scan (:func:`skyfactor.perception.
   nlos_delay.estimate_reflections`);
3. records, for every record left UNKNOWN, the :class:`~skyfactor.perception.classes.UnknownReason`: the
   record itself (unusable, no direction, below the mask), else the epoch's image, else its heading, else the
   camera's own reason (outside the image or the fish-eye circle, no valid segmentation).

It never raises for missing or corrupt sensor data: those epochs are noted, their records stay UNKNOWN with
the reason, and the estimators use them as plain measurements.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ...perception.classes import UnknownReason, Visibility
from ..datasets import FrameStatus, SensorBag
from .heading import camera_aligned_heading, heading_sigma_deg
from .reference import record_el_az, records_in_view
from .settings import PipelineSettings
from .types import Perception, SkySample

if TYPE_CHECKING:
    from ...estimation.velocity import HeadingAlignment
    from ...estimation.wls import WlsSettings
    from ...gnss.epoch import MeasurementTable
    from ...perception.sky_models import SkySettings
    from ..datasets import DatasetConfig, SensorFrame

__all__ = ["record_reasons", "run_perception"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

UNAVAILABLE = "unavailable"
"""Sensor status of every epoch when the perception modules cannot be imported."""

_IMAGE_REASON = {
    FrameStatus.MISSING.value: UnknownReason.NO_IMAGE,
    FrameStatus.CORRUPT.value: UnknownReason.IMAGE_CORRUPT,
    FrameStatus.NO_TOPIC.value: UnknownReason.NO_IMAGE_TOPIC,
    FrameStatus.NO_BAG.value: UnknownReason.NO_BAG,
    FrameStatus.NO_SENSORS.value: UnknownReason.NO_SENSORS,
    UNAVAILABLE: UnknownReason.PERCEPTION_UNAVAILABLE,
}
"""Image status of an epoch -> the reason of its unclassified records."""
_HEADING_REASON = {
    FrameStatus.MISSING.value: UnknownReason.HEADING_MISSING,
    FrameStatus.CORRUPT.value: UnknownReason.HEADING_CORRUPT,
    FrameStatus.NO_TOPIC.value: UnknownReason.NO_HEADING_TOPIC,
    FrameStatus.NO_BAG.value: UnknownReason.NO_BAG,
    FrameStatus.NO_SENSORS.value: UnknownReason.NO_SENSORS,
    UNAVAILABLE: UnknownReason.PERCEPTION_UNAVAILABLE,
}
"""Heading status of an epoch (with a usable image) -> the reason of its unclassified records."""


def record_reasons(
    table: MeasurementTable, el_rad: FloatArray, in_view: BoolArray, elev_mask_rad: float, has_reference: bool
) -> tuple[npt.NDArray[np.object_], npt.NDArray[np.object_]]:
    """The reasons ``(reason, detail)`` (M,) of the records no camera looks at, '' for those in view.

    In order: unusable (no pseudorange, ephemeris or health: the table's ``sv_reason``), no direction (no
    reference position, or no satellite position; ``has_reference`` False: no epoch had one), below the mask.
    """
    m = table.sat.shape[0]
    reason = np.full(m, UnknownReason.NONE.value, dtype=object)
    detail = np.full(m, "", dtype=object)
    unusable = ~table.sv_ok
    reason[unusable] = UnknownReason.UNUSABLE.value
    detail[unusable] = table.sv_reason[unusable].astype(object)
    no_dir = ~unusable & ~np.isfinite(el_rad)
    reason[no_dir] = UnknownReason.NO_REFERENCE.value
    detail[no_dir] = "" if has_reference else "WLS solved no epoch"
    below = ~unusable & ~no_dir & ~in_view
    reason[below] = UnknownReason.BELOW_MASK.value
    detail[below] = f"{math.degrees(elev_mask_rad):g} deg"
    return reason, detail


@dataclass
class _Records:
    """The per-record arrays the stage fills (M records)."""

    m: int
    cls: npt.NDArray[np.int8] = field(init=False)
    conf: FloatArray = field(init=False)
    delay: FloatArray = field(init=False)
    dsig: FloatArray = field(init=False)
    dspread: FloatArray = field(init=False)
    pix: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        self.cls = np.full(self.m, Visibility.UNKNOWN, np.int8)
        self.conf = np.zeros(self.m)
        self.delay = np.full(self.m, np.nan)
        self.dsig = np.full(self.m, np.nan)
        self.dspread = np.full(self.m, np.nan)
        self.pix = np.full((self.m, 2), np.nan)


@dataclass(frozen=True)
class _Geometry:
    """What the stage knows before any sensor: directions, records in view and their own reasons."""

    el_rad: FloatArray
    """(M,) elevation at the reference position [rad] (NaN: no direction)."""
    az_rad: FloatArray
    """(M,) azimuth at the reference position, clockwise from north [rad]."""
    in_view: BoolArray
    """(M,) usable record above the elevation mask."""
    reason: npt.NDArray[np.object_]
    """(M,) :class:`UnknownReason` value of each record, filled in as the stage goes ('' decided)."""
    detail: npt.NDArray[np.object_]
    """(M,) the detail of :attr:`reason`."""


def _geometry(table: MeasurementTable, p_ref_ecef_m: FloatArray, ws: WlsSettings) -> _Geometry:
    el, az = record_el_az(table, p_ref_ecef_m)
    in_view = records_in_view(table, el, ws)
    has_ref = bool(np.any(np.isfinite(p_ref_ecef_m)))
    reason, detail = record_reasons(table, el, in_view, ws.elev_mask_rad, has_ref)
    return _Geometry(el, az, in_view, reason, detail)


def _put(geo: _Geometry, rec: npt.NDArray[np.int64], reason: UnknownReason, detail: str = "") -> None:
    """Give the records ``rec`` (in view, still without a reason) ``reason``."""
    if rec.size:
        geo.reason[rec] = reason.value
        geo.detail[rec] = detail


def _empty_perception(
    table: MeasurementTable, geo: _Geometry, status: str, why: str, notes: tuple[str, ...] = ()
) -> Perception:
    """No sensor was used: every epoch ``status``, every record in view UNKNOWN for the image status's reason."""
    m, e = table.sat.shape[0], table.n_epochs
    st = (status,) * e
    _put(geo, np.flatnonzero(geo.in_view), _IMAGE_REASON.get(status, UnknownReason.NO_BAG),
         why if status == UNAVAILABLE else "")  # fmt: skip
    return Perception(
        cls=np.full(m, Visibility.UNKNOWN, np.int8),
        confidence=np.zeros(m),
        reason=geo.reason.astype(str).astype(np.str_),
        reason_detail=geo.detail.astype(str).astype(np.str_),
        reflection_delay_m=np.full(m, np.nan),
        delay_sigma_m=np.full(m, np.nan),
        delay_spread_m=np.full(m, np.nan),
        el_rad=geo.el_rad,
        az_rad=geo.az_rad,
        in_view=geo.in_view,
        pixel_xy=np.full((m, 2), np.nan),
        image_status=st,
        scan_status=st,
        heading_status=st,
        epoch_note=(f"sensors={status}",) * e if status != FrameStatus.OK.value else ("",) * e,
        camera=False,
        lidar=False,
        camera_reason=why,
        lidar_reason=why,
        notes=notes,
        heading_rad=np.full(e, np.nan),
        heading_sigma_rad=np.full(e, np.nan),
        heading_note=f"no AHRS heading: {why}",
    )


def _progress(iterable: Any, total: int, desc: str, enabled: bool) -> Any:
    if not enabled or total < 50:
        return iterable
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return iterable
    return tqdm(iterable, total=total, desc=desc, unit="epoch", file=sys.stderr, leave=False)


@dataclass
class _Pass:
    """The state of the pass over the epochs: the outputs per epoch and the counters of the summary."""

    image_status: list[str] = field(default_factory=list)
    scan_status: list[str] = field(default_factory=list)
    heading_status: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    samples: list[SkySample] = field(default_factory=list)
    n_classified: int = 0
    n_scan_tried: int = 0
    n_scan_failed: int = 0


def _sample_epochs(index_status: tuple[FrameStatus, ...], k: int) -> tuple[list[int], set[int]]:
    """The epochs with a matched image, and ``k`` of them spread over the recording (for the plots)."""
    ok_images = [i for i, st in enumerate(index_status) if st is FrameStatus.OK]
    want: set[int] = set()
    if ok_images and k > 0:
        k = min(k, len(ok_images))
        want = {ok_images[int(j)] for j in np.linspace(0, len(ok_images) - 1, k).round().astype(int)}
    return ok_images, want


def _classify(
    fr: SensorFrame,
    rec: npt.NDArray[np.int64],
    heading_rad: float,
    sigma_rad: float,
    config: DatasetConfig,
    settings: PipelineSettings,
    sky_settings: SkySettings | None,
    skyline: bool,
    out: _Records,
    geo: _Geometry,
) -> Any:
    """Classify the records ``rec`` of one frame; their reasons where UNKNOWN. Returns the call (or raises)."""
    from ...perception.visibility import VisibilitySettings, camera_for_image, classify_satellites

    cam = config.camera
    assert cam is not None and fr.image is not None
    model = camera_for_image(cam.model, fr.image)
    call = classify_satellites(
        fr.image, model, geo.el_rad[rec], geo.az_rad[rec], heading_rad, mount=cam.mount,
        method=settings.visibility_method, sky_settings=sky_settings, skyline=skyline,
        settings=VisibilitySettings(sigma_heading_rad=sigma_rad, foliage=settings.foliage),
    )  # fmt: skip
    out.cls[rec] = call.cls
    out.conf[rec] = call.confidence
    out.pix[rec] = call.pixel_xy
    geo.reason[rec] = [r.value for r in call.reason]
    geo.detail[rec] = list(call.reason_detail)
    return call


def _reflections(
    fr: SensorFrame,
    nl: npt.NDArray[np.int64],
    heading_rad: float,
    table: MeasurementTable,
    config: DatasetConfig,
    skyline: Any,
    out: _Records,
    geo: _Geometry,
) -> None:
    """Reflection delays of the NLOS records ``nl`` of one frame from its LiDAR scan (raises when corrupt)."""
    from ...factors.noise import candidate_delay_spread_m
    from ...perception.lidar import extract_facades
    from ...perception.nlos_delay import estimate_reflections

    assert fr.scan is not None
    antenna = None if config.antenna_body_m is None else np.array(config.antenna_body_m)
    fs = extract_facades(fr.scan, config.lidar.matrix)
    ests = estimate_reflections(
        fs,
        geo.el_rad[nl],
        geo.az_rad[nl],
        heading_rad,
        antenna,
        sats=[str(x) for x in table.sat[nl]],
        skyline=skyline,
    )
    for r, est in zip(nl, ests, strict=True):
        if est.ok:
            out.delay[r] = est.reflection_delay_m
            out.dsig[r] = est.sigma_m
            ds = [c.delay_mirror_m if est.mode.name == "MIRROR" else c.delay_paper_m for c in est.candidates]
            out.dspread[r] = candidate_delay_spread_m(ds)


def _unclassified_reason(
    geo: _Geometry, rec: npt.NDArray[np.int64], image_state: str, image_detail: str, heading_status: str,
    config: DatasetConfig,
) -> None:  # fmt: skip
    """The reason of the in-view records of an epoch the camera did not classify: no camera model, else the
    epoch's image, else its heading."""
    sensors, topics = config.sensors, config.topics
    image_reason = _IMAGE_REASON.get(image_state)
    if config.camera is None:
        _put(geo, rec, UnknownReason.NO_CAMERA)
    elif image_reason is UnknownReason.NO_IMAGE:
        _put(geo, rec, image_reason, f"none within {sensors.tolerance_s:g} s" if sensors is not None else "")
    elif image_reason is UnknownReason.IMAGE_CORRUPT:
        _put(geo, rec, image_reason, image_detail)
    elif image_reason is UnknownReason.NO_IMAGE_TOPIC:
        _put(geo, rec, image_reason, topics.image)
    elif image_reason is not None:
        _put(geo, rec, image_reason)
    else:  # the image was there: the heading was not
        heading_reason = _HEADING_REASON.get(heading_status, UnknownReason.HEADING_CORRUPT)
        detail = ""
        if heading_reason is UnknownReason.HEADING_MISSING and sensors is not None:
            detail = f"no AHRS orientation within {sensors.imu_tolerance_s:g} s"
        elif heading_reason is UnknownReason.NO_HEADING_TOPIC:
            detail = topics.imu
        _put(geo, rec, heading_reason, detail)


def _epoch(
    i: int,
    bag: SensorBag,
    table: MeasurementTable,
    config: DatasetConfig,
    settings: PipelineSettings,
    aligned: HeadingAlignment | None,
    sky_settings: SkySettings | None,
    need_lidar: bool,
    want: set[int],
    out: _Records,
    geo: _Geometry,
    ps: _Pass,
) -> None:
    """Steps 1-3 of the module docstring for epoch ``i``."""
    cam = config.camera
    fr = bag.frame(i, image=cam is not None, scan=need_lidar)
    heading_i_rad = float(aligned.heading_rad[i]) if aligned is not None else fr.heading_rad
    sigma_i_rad = float(aligned.sigma_rad[i]) if aligned is not None else math.radians(2.0)
    s0, s1 = int(table.epoch_start[i]), int(table.epoch_start[i + 1])
    rec = np.arange(s0, s1)[geo.in_view[s0:s1]]
    image_state, scan_state = fr.image_status.value, fr.scan_status.value
    image_detail = fr.image_detail
    extra: list[str] = []
    heading_ok = math.isfinite(heading_i_rad)
    skyline = None
    classified = False
    if need_lidar and bag.index.scan_status[i] is FrameStatus.OK:
        ps.n_scan_tried += 1
        ps.n_scan_failed += fr.scan is None
    if cam is not None and fr.image is not None and heading_ok and rec.size:
        try:
            call = _classify(
                fr, rec, heading_i_rad, sigma_i_rad, config, settings, sky_settings, need_lidar, out, geo
            )
            skyline = call.skyline
            classified = True
            ps.n_classified += 1
            if i in want:
                ps.samples.append(SkySample(i, fr.image, call.pixel_xy, call.cls.copy(), table.sat[rec]))
        except Exception as exc:  # a bad image marks the epoch, the run goes on
            image_state = FrameStatus.CORRUPT.value
            image_detail = f"{type(exc).__name__}: {str(exc)[:60]}"
            extra.append(f"image=corrupt({image_detail})")
    if not classified:
        _unclassified_reason(geo, rec, image_state, image_detail, fr.heading_status.value, config)
    nl = rec[out.cls[rec] == Visibility.NLOS]
    if need_lidar and fr.scan is not None and heading_ok and nl.size:
        try:
            _reflections(fr, nl, heading_i_rad, table, config, skyline, out, geo)
        except Exception as exc:
            ps.n_scan_failed += 1
            scan_state = FrameStatus.CORRUPT.value
            extra.append(f"scan=corrupt({type(exc).__name__}: {str(exc)[:60]})")
    ps.image_status.append(image_state)
    ps.scan_status.append(scan_state)
    ps.heading_status.append(fr.heading_status.value)
    ps.notes.append("; ".join([n for n in [fr.note, *extra] if n]))


def _camera_reason(config: DatasetConfig, ps: _Pass, ok_images: list[int], n_img_corrupt: int) -> str:
    """Why the camera classified no epoch ('' when it classified some)."""
    if config.camera is None:
        return "the dataset has no [camera] model"
    if ps.n_classified:
        return ""
    if ok_images and n_img_corrupt == len(ok_images):
        return f"no sky image decodes (all {n_img_corrupt} matched to epochs are corrupt)"
    hd = ps.heading_status
    if hd and all(h == FrameStatus.CORRUPT.value for h in hd):
        return f"no AHRS orientation is usable (all {len(hd)} matched are NaN, infinite or not unit)"
    return "no epoch had a usable sky image and heading"


def _window_heading(
    ahrs_rad: FloatArray, aligned: HeadingAlignment | None, config: DatasetConfig, settings: PipelineSettings
) -> tuple[FloatArray, FloatArray, str]:
    """The heading ``window`` gets: the AHRS with its sigma, refined where the camera found the bias."""
    e = ahrs_rad.shape[0]
    heading = ahrs_rad.copy()
    n_heading = int(np.isfinite(heading).sum())
    if not n_heading:
        assert config.sensors is not None
        why = (
            f"no AHRS heading ({config.topics.imu}) within {config.sensors.imu_tolerance_s:g} s of any epoch"
        )
        return heading, np.full(e, np.nan), why
    sigma_deg, how = heading_sigma_deg(config, settings)
    sigma = np.where(np.isfinite(heading), math.radians(sigma_deg), np.nan)
    note = f"AHRS heading on {n_heading}/{e} epochs, {how}"
    if aligned is not None and settings.window_refined_heading and np.any(aligned.estimated):
        refined = aligned.estimated & np.isfinite(heading)
        heading = np.where(refined, aligned.heading_rad, heading)
        sigma = np.where(refined, aligned.sigma_rad, sigma)
        note += f"; refined by the camera and C/N0 on {int(refined.sum())} epochs"
    return heading, sigma, note


def run_perception(
    table: MeasurementTable,
    p_ref_ecef_m: FloatArray,
    config: DatasetConfig,
    wls_settings: WlsSettings,
    settings: PipelineSettings = PipelineSettings(),
    *,
    need_lidar: bool = True,
) -> tuple[Perception, tuple[SkySample, ...]]:
    """Classify every in-view record with the sky camera and estimate NLOS delays from the LiDAR.

    ``p_ref_ecef_m`` ``(E, 3)``: receiver positions the satellite directions are computed from (NaN: the
    epoch is not classified). Never raises for missing or corrupt sensor data: those epochs are noted.
    """
    geo = _geometry(table, p_ref_ecef_m, wls_settings)
    if config.sensors is None:
        why = "the dataset has no [sensors] (GNSS only)"
        return _empty_perception(table, geo, FrameStatus.NO_SENSORS.value, why), ()
    try:  # the perception modules need opencv, scipy and open3d
        from ...perception import lidar, nlos_delay, visibility  # noqa: F401
        from ...perception.sky_models import sky_settings_for
    except ImportError as exc:
        return _empty_perception(table, geo, UNAVAILABLE, f"perception modules not importable ({exc})"), ()

    e = table.n_epochs
    out = _Records(table.sat.shape[0])
    ps = _Pass()
    cam = config.camera
    sky_settings = sky_settings_for(cam.sky_model) if cam is not None else None
    with SensorBag(config, table.week, table.tow_s) as bag:
        ix = bag.index
        if ix.image_status and ix.image_status[0] in (FrameStatus.NO_BAG, FrameStatus.NO_SENSORS):
            st = ix.image_status[0].value
            return _empty_perception(table, geo, st, "; ".join(ix.notes) or "no sensor bag", ix.notes), ()
        ok_images, want = _sample_epochs(ix.image_status, settings.sky_image_samples)
        scans_matched = any(st is FrameStatus.OK for st in ix.scan_status)
        aligned = (
            camera_aligned_heading(
                bag, table, p_ref_ecef_m, config, wls_settings, settings, geo.el_rad, geo.az_rad, geo.in_view
            )
            if settings.align_heading
            else None
        )
        for i in _progress(range(e), e, "perception", settings.progress):
            _epoch(i, bag, table, config, settings, aligned, sky_settings, need_lidar, want, out, geo, ps)
        notes = ix.notes
        n_img_corrupt = sum(st == FrameStatus.CORRUPT.value for st in ps.image_status)
        if n_img_corrupt:  # counted in the summary: their satellites are 'unknown' (corrupt image)
            notes = (
                *notes,
                f"{n_img_corrupt} of {len(ok_images)} sky images matched to epochs do not decode",
            )
        ahrs = np.asarray(ix.heading_rad, dtype=np.float64)
    heading, heading_sigma, heading_note = _window_heading(ahrs, aligned, config, settings)
    lidar_ok = scans_matched and (ps.n_scan_tried == 0 or ps.n_scan_failed < ps.n_scan_tried)
    lidar_reason = ""
    if not scans_matched:
        lidar_reason = f"no LiDAR scan ({config.topics.points}) within the tolerance of any epoch"
    elif not lidar_ok:
        lidar_reason = "every LiDAR scan used was corrupt"
    perception = Perception(
        cls=out.cls,
        confidence=out.conf,
        reason=geo.reason.astype(str).astype(np.str_),
        reason_detail=geo.detail.astype(str).astype(np.str_),
        reflection_delay_m=out.delay,
        delay_sigma_m=out.dsig,
        delay_spread_m=out.dspread,
        el_rad=geo.el_rad,
        az_rad=geo.az_rad,
        in_view=geo.in_view,
        pixel_xy=out.pix,
        image_status=tuple(ps.image_status),
        scan_status=tuple(ps.scan_status),
        heading_status=tuple(ps.heading_status),
        epoch_note=tuple(ps.notes),
        camera=ps.n_classified > 0,
        lidar=lidar_ok,
        camera_reason=_camera_reason(config, ps, ok_images, n_img_corrupt),
        lidar_reason=lidar_reason,
        notes=notes,
        heading_rad=heading,
        heading_sigma_rad=heading_sigma,
        heading_note=heading_note,
    )
    return perception, tuple(ps.samples)
