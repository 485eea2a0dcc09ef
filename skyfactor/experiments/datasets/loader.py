"""The ``dataset.toml`` loader: every table and key checked, paths resolved (settings: :mod:`.config`).

A dataset file names one recording (paths relative to the file; see ARCHITECTURE.md). The simulator
writes a complete one beside each recording (:mod:`skyfactor.experiments.simulation`); every table but
``[dataset]`` is optional::

    [dataset]
    name = "hk_tst_20190428"
    obs = "COM3_190428_124409.obs"
    nav = ["hksc1180.19n", "hksc1180.19b"]
    systems = ["G", "C"]              # default ["G", "C", "E"]
    max_prn = { C = 63 }              # highest PRN per system (default RTKLIB's)
    # simulated, seed, scene: free metadata of simulated recordings

    [gnss]                            # optional: where the observations come from
    source = "rinex"                  # | "bag": ublox_msgs/RxmRAWX messages of a ROS1 / ROS2 bag (then no obs)
    bag = "sensors.bag"               # the bag (default: [sensors] bag)
    topic = "/ublox/rxmraw"           # the u-blox driver's raw-measurement topic (default shown)

    [truth]                           # only the metrics read it
    format = "week_tow_llh_csv"       # | "static_llh" (llh = [lat_deg, lon_deg, h_m]) | "static_ecef" (xyz = [...])
    path = "groundTruth_TST.csv"      # | "skyfactor" (the simulator's truth/trajectory.csv)
    signals = "truth/signals.csv"     # signal truth (default for skyfactor: signals.csv beside path, if present)
    tolerance_s = 0.1                 # nearest truth sample within this of an epoch

    [sensors]                         # a ROS1 (.bag) or ROS2 (folder) bag, read with rosbags' AnyReader
    bag = "sensors.bag"
    format = "ros1"                   # informational: AnyReader tells the versions apart
    tolerance_s = 0.5                 # nearest image / scan within this of an epoch
    imu_tolerance_s = 0.1             # nearest AHRS orientation within this of an epoch
    stamp_offset_s = 0.0              # added to the message stamps (UTC unix time) before matching
    [sensors.topics]                  # defaults shown
    image = "/camera/image_color/compressed"   # sensor_msgs/CompressedImage or sensor_msgs/Image
    points = "/velodyne_points"                # sensor_msgs/PointCloud2
    imu = "/imu/data"                          # sensor_msgs/Imu: orientation of the body in ENU
    [sensors.frames]                  # header frame_id per role (informational)

    [camera]                          # model and parameters named as the skyfactor.perception.camera fields
    model = "paper"                   # paper (f_px, cx, cy) | equidistant (f_px, cx, cy) |
    width = 640                       #   kannala-brandt (fx, fy, cx, cy, k1..k4) |
    height = 640                      #   omni (xi, fu, fv, cu, cv, k1, k2, p1, p2); max_theta_rad optional
    f_px = 182.2                      # or kalibr = "camchain.yaml" (kalibr_camera = "cam0")
    mirrored = true                   # the CameraMount: mirrored, rotation_deg, tilt_forward_deg, tilt_right_deg
    rotation_deg = 0.0
    sky_model = "urban"               # sky model for this camera: urban (default) | rendered | learned

    [lidar]                           # model, rate_hz, max_range_m, frame: informational
    T_body_lidar = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 2.05], [0, 0, 0, 1]]   # else from [extrinsics]

    [imu]                             # rate_hz, orientation: informational
    heading_noise_deg = 0.5           # AHRS heading noise (the pipeline's heading sigma starts from it)
    forward_axis = "y"                # body axis pointing forward: "y" (skyfactor: x right, y forward), "x" (REP-103)
    heading_offset_deg = 0.0          # added to the heading read from the orientation
    gravity_mps2 = 9.7876             # GNSS/INS: local gravity (default WGS-84 normal gravity at the first fix)
    gyro_noise_dps_rthz = 0.03        # GNSS/INS: gyro / accelerometer white-noise densities (default: MTi-10 class)
    accel_noise_mps2_rthz = 0.0008

    [extrinsics]                      # body frame x right, y forward, z up [m]
    gnss_antenna_m = [0.0, 0.0, 1.9]  # the antenna (origin of the NLOS reflection geometry)
    lidar_m = [0.0, 0.0, 2.05]        # LiDAR origin; lidar_yaw_deg its yaw about z (p_b = R_z(yaw) p_l + t)
    lidar_yaw_deg = 0.0
    # camera_m, camera_rotation_deg (used when [camera] has no rotation_deg), imu_m

Unknown tables and keys are errors (a typo must not fall back to a default silently). Every value is checked
for its type, finiteness and physical range where it is read, informational keys included (a NaN, zero or
negative focal length, rate or range, an infinite rotation or lever arm, a ``T_body_lidar`` that is not rigid
are errors; the camera rules are :func:`skyfactor.perception.camera.camera_problems`), and a file that is not
UTF-8 is named with the line of its first bad byte. Error messages name the file, the line of the key when it
can be found, the key and what is allowed: ``dataset.toml:3: [dataset] obs: file not found: ...``,
``dataset.toml:8: [camera] f_px: must be > 0 px (a focal length), got 0.0``.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError, InputFileError
from .config import (
    DEFAULT_TOPICS,
    CameraConfig,
    DatasetConfig,
    GnssConfig,
    GnssSource,
    ImuConfig,
    LidarConfig,
    SensorsConfig,
    TopicsConfig,
    TruthConfig,
    TruthFormat,
)
from .toml_doc import TomlDoc

__all__ = [
    "load_dataset",
]


_CAMERA_FIELDS = {
    "f_px", "cx", "cy", "fx", "fy", "k1", "k2", "k3", "k4", "xi", "fu", "fv", "cu", "cv", "p1", "p2", "max_theta_rad",
}  # fmt: skip
_KEYS: dict[str, set[str]] = {
    "dataset": {"name", "obs", "nav", "systems", "max_prn", "simulated", "seed", "scene", "description"},
    "truth": {"format", "path", "llh", "xyz", "signals", "tolerance_s"},
    "sensors": {"bag", "format", "tolerance_s", "imu_tolerance_s", "stamp_offset_s", "topics", "frames"},
    "sensors.topics": {"image", "points", "imu"},
    "camera": {
        "model", "kalibr", "kalibr_camera", "width", "height", "mirrored", "rotation_deg", "tilt_forward_deg",
        "tilt_right_deg", "rate_hz", "sky_model", *_CAMERA_FIELDS,
    },
    "lidar": {"model", "rate_hz", "max_range_m", "frame", "T_body_lidar"},
    "imu": {
        "rate_hz", "orientation", "heading_noise_deg", "forward_axis", "heading_offset_deg", "gravity_mps2",
        "gyro_noise_dps_rthz", "accel_noise_mps2_rthz",
    },
    "gnss": {"source", "bag", "topic"},
    "extrinsics": {"gnss_antenna_m", "camera_m", "camera_rotation_deg", "lidar_m", "lidar_yaw_deg", "imu_m"},
}  # fmt: skip
_TOP_TABLES = ("dataset", "gnss", "truth", "sensors", "camera", "lidar", "imu", "extrinsics")


def load_dataset(path: str | Path) -> DatasetConfig:
    """Read a ``dataset.toml`` (see the module docstring); paths are resolved relative to the file.

    Raises :class:`InputFileError` naming the file, line and key for a missing file, an unknown key or a value
    of the wrong type. A missing bag is *not* an error here: the run marks every epoch ``no_bag`` instead.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputFileError(p, f"cannot read the dataset file ({exc.strerror}); check the path") from None
    except UnicodeDecodeError as exc:
        raw = p.read_bytes()
        line = raw[: exc.start].count(b"\n") + 1
        raise InputFileError(
            p,
            f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); save it as UTF-8",
            line=line,
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise InputFileError(p, f"not valid TOML: {exc}", line=int(m.group(1)) if m else None) from None
    p = p.resolve()
    doc = TomlDoc(p, text, data, _KEYS)
    unknown = sorted(set(data) - set(_TOP_TABLES))
    if unknown:
        raise InputFileError(
            p,
            f"unknown table [{unknown[0]}] (known tables: {', '.join(f'[{k}]' for k in _TOP_TABLES)})",
            line=doc.line_of(unknown[0]),
        )
    ds = doc.table("dataset")
    if ds is None:
        raise InputFileError(p, "no [dataset] table; it must name at least obs and nav")
    name = doc.str_("dataset", ds, "name", default=p.parent.name or p.stem)
    gnss = _gnss_config(doc, ds)
    obs = doc.file("dataset", ds, "obs") if gnss.bag is None else gnss.bag
    nav_v = ds.get("nav")
    if isinstance(nav_v, str):
        nav_v = [nav_v]
    if not isinstance(nav_v, list) or not nav_v:
        raise doc.error("dataset", "nav", f"must be a path or a non-empty list of paths, got {nav_v!r}")
    nav = tuple(doc.file("dataset", ds, "nav", value=v) for v in nav_v)
    systems_v = ds.get("systems", ["G", "C", "E"])
    if isinstance(systems_v, str):
        systems_v = [s.strip() for s in systems_v.split(",")]
    known = {"G", "R", "E", "C", "J", "S", "I"}
    if not isinstance(systems_v, list) or not systems_v or not all(s in known for s in systems_v):
        raise doc.error(
            "dataset", "systems", f"must list RINEX system letters out of {sorted(known)}, got {systems_v!r}"
        )
    max_prn_v = ds.get("max_prn", {})
    if not isinstance(max_prn_v, dict) or not all(
        k in known and isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= MAX_PRN
        for k, v in max_prn_v.items()
    ):
        raise doc.error(
            "dataset",
            "max_prn",
            f"must be a table of system letter = integer PRN in [1, {MAX_PRN}], got {max_prn_v!r}",
        )
    _check_meta(doc, ds)
    ext = doc.table("extrinsics") or {}
    lever = {"minimum": -MAX_LEVER_ARM_M, "maximum": MAX_LEVER_ARM_M}
    ant = doc.floats("extrinsics", ext, "gnss_antenna_m", 3, **lever) if "gnss_antenna_m" in ext else None
    if "camera_m" in ext:  # informational, but a NaN or a typo there must not pass unseen
        doc.floats("extrinsics", ext, "camera_m", 3, **lever)
    imu_m = doc.floats("extrinsics", ext, "imu_m", 3, **lever) if "imu_m" in ext else None
    return DatasetConfig(
        name=name,
        source=p,
        obs=obs,
        nav=nav,
        systems=tuple(systems_v),
        max_prn={str(k): int(v) for k, v in max_prn_v.items()},
        truth=_truth_config(doc),
        sensors=_sensors_config(doc),
        camera=_camera_config(doc, ext),
        lidar=_lidar_config(doc, ext),
        imu=_imu_config(doc),
        antenna_body_m=None if ant is None else (ant[0], ant[1], ant[2]),
        imu_body_m=None if imu_m is None else (imu_m[0], imu_m[1], imu_m[2]),
        meta={k: ds[k] for k in ("simulated", "seed", "scene", "description") if k in ds},
        gnss=gnss,
    )


MIN_RATE_HZ = 1.0e-3
"""Smallest sensor rate accepted in the informational ``rate_hz`` keys [Hz]: slower than one frame per ~17
minutes is no sensor stream (a typo such as ``1e-300``)."""
MAX_RATE_HZ = 1.0e6
"""Largest sensor rate accepted in the informational ``rate_hz`` keys [Hz]."""
MAX_PRN = 99
"""Highest PRN a RINEX satellite id can carry (two digits)."""
MAX_LEVER_ARM_M = 100.0
"""Largest magnitude of a lever-arm coordinate in ``[extrinsics]`` / ``T_body_lidar`` [m] (a vehicle)."""
MAX_STAMP_OFFSET_S = 1.0e9
"""Largest magnitude of ``[sensors] stamp_offset_s`` [s] (about 31 years)."""
MAX_TOLERANCE_S = 86_400.0
"""Largest matching tolerance [s] (one day)."""
EARTH_RADIUS_RANGE_M = (6.30e6, 6.45e6)
"""Geocentric distances a static truth position may have [m] (the Earth's surface, -70 km to +70 km)."""


def _check_meta(doc: TomlDoc, ds: dict[str, Any]) -> None:
    """The free metadata of ``[dataset]`` still has fixed types."""
    if "simulated" in ds:
        doc.bool_("dataset", ds, "simulated", False)
    if "seed" in ds and (isinstance(ds["seed"], bool) or not isinstance(ds["seed"], int)):
        raise doc.error("dataset", "seed", f"must be an integer, got {ds['seed']!r}")
    for key in ("scene", "description"):
        if key in ds and not isinstance(ds[key], str):
            raise doc.error("dataset", key, f"must be a string, got {ds[key]!r}")


def _informational(
    doc: TomlDoc, table: str, t: dict[str, Any], numbers: dict[str, tuple[float, float]]
) -> None:
    """Informational keys are not used, but must still be what they claim: ``numbers`` maps a key to its
    range ``(lo, hi]`` (a zero, negative or NaN rate is an error, not a note)."""
    for key, (lo, hi) in numbers.items():
        if key in t:
            doc.float_(table, t, key, None, lo, hi, above=True)


def _gnss_config(doc: TomlDoc, ds: dict[str, Any]) -> GnssConfig:
    """``[gnss]``: RINEX (``[dataset] obs``) or a bag's RxmRAWX messages (then ``obs`` must not be given)."""
    t = doc.table("gnss")
    if t is None:
        return GnssConfig()
    src = doc.str_("gnss", t, "source", GnssSource.RINEX.value)
    try:
        source = GnssSource(src)
    except ValueError:
        choices = ", ".join(f"'{s.value}'" for s in GnssSource)
        raise doc.error("gnss", "source", f"must be one of {choices}, got {src!r}") from None
    topic = doc.str_("gnss", t, "topic", GnssConfig.topic)
    if not topic.startswith("/"):
        raise doc.error(
            "gnss", "topic", f"must be an absolute ROS topic name starting with '/', got {topic!r}"
        )
    if source is GnssSource.RINEX:
        extra = sorted({"bag", "topic"} & set(t))
        if extra:
            raise doc.error(
                "gnss", extra[0], 'is only used with source = "bag"; remove it or set source = "bag"'
            )
        return GnssConfig()
    if "obs" in ds:
        raise doc.error(
            "dataset",
            "obs",
            'is given with [gnss] source = "bag"; the observations come from the bag, remove one',
        )
    if "bag" in t:
        bag = doc.file("gnss", t, "bag")
    else:
        sensors = doc.table("sensors") or {}
        if "bag" not in sensors:
            raise doc.error("gnss", "source", '"bag" needs [gnss] bag (or [sensors] bag): the bag to read')
        bag = doc.file("sensors", sensors, "bag")
    return GnssConfig(source=source, bag=bag, topic=topic)


def _truth_config(doc: TomlDoc) -> TruthConfig | None:
    t = doc.table("truth")
    if t is None:
        return None
    fmt_s = doc.str_("truth", t, "format")
    try:
        fmt = TruthFormat(fmt_s)
    except ValueError:
        raise doc.error(
            "truth",
            "format",
            f"unknown format {fmt_s!r}; choose one of {', '.join(f.value for f in TruthFormat)}",
        ) from None
    tol = doc.float_("truth", t, "tolerance_s", 0.1, 0.0, MAX_TOLERANCE_S)
    path = llh = xyz = signals = None
    if fmt in (TruthFormat.WEEK_TOW_LLH_CSV, TruthFormat.SKYFACTOR):
        path = doc.file("truth", t, "path")
    elif fmt is TruthFormat.STATIC_LLH:
        a = doc.floats("truth", t, "llh", 3)
        doc.number("truth", "llh", a[0], -90.0, 90.0, what="latitude [deg] ")
        doc.number("truth", "llh", a[1], -180.0, 360.0, what="longitude [deg] ")
        doc.number("truth", "llh", a[2], -1.0e4, 1.0e5, what="height [m] ")
        llh = (a[0], a[1], a[2])
    else:
        a = doc.floats("truth", t, "xyz", 3)
        lo, hi = EARTH_RADIUS_RANGE_M
        doc.number("truth", "xyz", math.hypot(*a), lo, hi, what="the distance from the Earth's centre [m] ")
        xyz = (a[0], a[1], a[2])
    if "signals" in t:
        signals = doc.file("truth", t, "signals")
    elif fmt is TruthFormat.SKYFACTOR and path is not None and (path.parent / "signals.csv").exists():
        signals = path.parent / "signals.csv"
    return TruthConfig(fmt, path, llh, xyz, signals, tol)


def _sensors_config(doc: TomlDoc) -> SensorsConfig | None:
    t = doc.table("sensors")
    if t is None:
        return None
    if "format" in t and doc.str_("sensors", t, "format") not in ("ros1", "ros2"):
        raise doc.error("sensors", "format", f"must be 'ros1' or 'ros2', got {t['format']!r}")
    frames = t.get("frames", {})
    if not isinstance(frames, dict) or not all(isinstance(v, str) for v in frames.values()):
        raise doc.error("sensors", "frames", f"must be a table of role = frame_id strings, got {frames!r}")
    tt = doc.table("sensors.topics") or {}
    d = DEFAULT_TOPICS
    topics = TopicsConfig(
        image=doc.str_("sensors.topics", tt, "image", d.image),
        points=doc.str_("sensors.topics", tt, "points", d.points),
        imu=doc.str_("sensors.topics", tt, "imu", d.imu),
    )
    return SensorsConfig(
        bag=doc.file("sensors", t, "bag", must_exist=False),
        tolerance_s=doc.float_("sensors", t, "tolerance_s", 0.5, 0.0, MAX_TOLERANCE_S),
        imu_tolerance_s=doc.float_("sensors", t, "imu_tolerance_s", 0.1, 0.0, MAX_TOLERANCE_S),
        stamp_offset_s=doc.float_(
            "sensors", t, "stamp_offset_s", 0.0, -MAX_STAMP_OFFSET_S, MAX_STAMP_OFFSET_S
        ),
        topics=topics,
    )


_CAMERA_CLASSES = {
    "paper": "PaperCamera",
    "equidistant": "EquidistantCamera",
    "kannala-brandt": "KannalaBrandtCamera",
    "omni": "OmniRadtanCamera",
}


def _camera_config(doc: TomlDoc, ext: dict[str, Any]) -> CameraConfig | None:
    t = doc.table("camera")
    if t is None:
        return None
    import dataclasses

    from ...perception import camera as cam

    rot_default = doc.float_("extrinsics", ext, "camera_rotation_deg", 0.0, -360.0, 360.0)
    mount = cam.CameraMount(
        rotation_rad=math.radians(doc.float_("camera", t, "rotation_deg", rot_default, -360.0, 360.0)),
        tilt_forward_rad=math.radians(doc.float_("camera", t, "tilt_forward_deg", 0.0, -90.0, 90.0)),
        tilt_right_rad=math.radians(doc.float_("camera", t, "tilt_right_deg", 0.0, -90.0, 90.0)),
        mirrored=doc.bool_("camera", t, "mirrored", True),
    )
    _informational(doc, "camera", t, {"rate_hz": (MIN_RATE_HZ, MAX_RATE_HZ)})
    from ...perception.sky_models import SKY_MODEL_NAMES

    sky_model = doc.str_("camera", t, "sky_model", "urban")
    if sky_model not in SKY_MODEL_NAMES:
        raise doc.error(
            "camera", "sky_model", f"unknown sky model {sky_model!r}; choose {', '.join(SKY_MODEL_NAMES)}"
        )
    if "kalibr" in t:
        clash = sorted((set(t) & _CAMERA_FIELDS) | ({"model"} & set(t)))
        if clash:
            raise doc.error(
                "camera",
                clash[0],
                "is given with kalibr = ...; the model comes from the Kalibr file, remove one",
            )
        yaml = doc.file("camera", t, "kalibr")
        model: cam.CameraModel = cam.load_kalibr_camera(yaml, doc.str_("camera", t, "kalibr_camera", "cam0"))
        if "width" in t or "height" in t:
            w = doc.int_("camera", t, "width", model.width, 1, cam.MAX_IMAGE_SIDE_PX)
            h = doc.int_("camera", t, "height", model.height, 1, cam.MAX_IMAGE_SIDE_PX)
            try:
                model = model.scaled(w, h)
            except ConfigError as exc:
                raise doc.error("camera", "width", str(exc)) from None
        return CameraConfig(model, mount, sky_model)
    kind = doc.str_("camera", t, "model")
    if kind not in _CAMERA_CLASSES:
        raise doc.error(
            "camera",
            "model",
            f"unknown model {kind!r}; choose {', '.join(_CAMERA_CLASSES)} (or kalibr = a YAML file)",
        )
    cls = getattr(cam, _CAMERA_CLASSES[kind])
    w = doc.int_("camera", t, "width", None, 1, cam.MAX_IMAGE_SIDE_PX)
    h = doc.int_("camera", t, "height", w, 1, cam.MAX_IMAGE_SIDE_PX)
    kwargs: dict[str, Any] = {"width": w, "height": h}
    centre = {"cx": (w - 1) / 2.0, "cy": (h - 1) / 2.0, "cu": (w - 1) / 2.0, "cv": (h - 1) / 2.0}
    names = {f.name for f in dataclasses.fields(cls)}
    for f in dataclasses.fields(cls):
        if f.name in ("width", "height"):
            continue
        if f.name in t:
            kwargs[f.name] = doc.float_("camera", t, f.name, None)
        elif f.name in centre:
            kwargs[f.name] = centre[f.name]
        elif f.default is dataclasses.MISSING or f.name in ("f_px",):
            raise doc.error("camera", f.name, f"missing (required by the {kind} model)")
    extra = sorted((set(t) & _CAMERA_FIELDS) - names)
    if extra:
        raise doc.error(
            "camera", extra[0], f"not a parameter of the {kind} model (its: {', '.join(sorted(names))})"
        )
    model = cls(**kwargs)
    bad = cam.camera_problems(model)
    if bad:
        field_name, problem = bad[0]
        raise doc.error("camera", field_name, f"{problem} (the {kind} model)")
    return CameraConfig(model, mount, sky_model)


def _lidar_config(doc: TomlDoc, ext: dict[str, Any]) -> LidarConfig:
    t = doc.table("lidar") or {}
    _informational(doc, "lidar", t, {"rate_hz": (MIN_RATE_HZ, MAX_RATE_HZ), "max_range_m": (0.0, 1.0e4)})
    for key in ("model", "frame"):
        if key in t:
            doc.str_("lidar", t, key)
    if "T_body_lidar" in t:
        m = t["T_body_lidar"]
        ok = isinstance(m, list) and len(m) == 4 and all(isinstance(r, list) and len(r) == 4 for r in m)
        ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for r in m for x in r)
        what = "must be 4 rows of 4 finite numbers: a rotation in the top-left 3x3, the lever arm [m] in the "
        what += f"last column (|t| <= {MAX_LEVER_ARM_M:g} m) and a last row 0 0 0 1"
        if not ok:
            raise doc.error("lidar", "T_body_lidar", f"{what}; got {m!r}")
        try:
            arr = np.array(m, dtype=np.float64)
        except OverflowError:
            raise doc.error("lidar", "T_body_lidar", f"{what}; got {m!r}") from None
        r3 = arr[:3, :3]
        if (
            not np.all(np.isfinite(arr))
            or not np.allclose(r3 @ r3.T, np.eye(3), atol=1e-6)
            or not np.linalg.det(r3) > 0.0
            or not np.array_equal(arr[3], [0.0, 0.0, 0.0, 1.0])
            or not np.all(np.abs(arr[:3, 3]) <= MAX_LEVER_ARM_M)
        ):
            raise doc.error("lidar", "T_body_lidar", f"{what}; got {m!r}")
        return LidarConfig(tuple(tuple(float(x) for x in r) for r in arr))
    lever = {"minimum": -MAX_LEVER_ARM_M, "maximum": MAX_LEVER_ARM_M}
    off = doc.floats("extrinsics", ext, "lidar_m", 3, **lever) if "lidar_m" in ext else (0.0, 0.0, 0.0)
    yaw = math.radians(doc.float_("extrinsics", ext, "lidar_yaw_deg", 0.0, -360.0, 360.0))
    c, s = math.cos(yaw), math.sin(yaw)
    rows = ((c, -s, 0.0, off[0]), (s, c, 0.0, off[1]), (0.0, 0.0, 1.0, off[2]), (0.0, 0.0, 0.0, 1.0))
    return LidarConfig(rows)


def _imu_config(doc: TomlDoc) -> ImuConfig:
    t = doc.table("imu")
    if t is None:
        return ImuConfig()
    axis = doc.str_("imu", t, "forward_axis", "y")
    if axis not in ("x", "y"):
        raise doc.error("imu", "forward_axis", f"must be 'x' or 'y', got {axis!r}")
    _informational(doc, "imu", t, {"rate_hz": (MIN_RATE_HZ, MAX_RATE_HZ)})
    noise = doc.float_("imu", t, "heading_noise_deg", None, 0.0, 180.0) if "heading_noise_deg" in t else None
    if "orientation" in t:
        doc.str_("imu", t, "orientation")
    opt = {
        key: doc.float_("imu", t, key, None, lo, hi) if key in t else None
        for key, lo, hi in (("gravity_mps2", 9.7, 9.9), ("gyro_noise_dps_rthz", 1e-6, 10.0),
                            ("accel_noise_mps2_rthz", 1e-7, 10.0))
    }  # fmt: skip
    return ImuConfig(axis, doc.float_("imu", t, "heading_offset_deg", 0.0, -360.0, 360.0), noise, **opt)
