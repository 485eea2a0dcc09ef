"""Dataset settings: the typed, frozen dataclasses a ``dataset.toml`` is loaded into (:mod:`.loader`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .ublox_msgs import DEFAULT_RAWX_TOPIC

if TYPE_CHECKING:
    from ...perception.camera import CameraMount
    from ...perception.camera_models import CameraModel

__all__ = [
    "DEFAULT_TOPICS",
    "CameraConfig",
    "DatasetConfig",
    "GnssConfig",
    "GnssSource",
    "ImuConfig",
    "LidarConfig",
    "SensorsConfig",
    "TopicsConfig",
    "TruthConfig",
    "TruthFormat",
]

FloatArray = npt.NDArray[np.float64]


class TruthFormat(StrEnum):
    """Formats of ``[truth] format``."""

    WEEK_TOW_LLH_CSV = "week_tow_llh_csv"
    """UrbanNav: ``week,tow,lat_deg,lon_deg,h_m`` rows, no header."""
    STATIC_LLH = "static_llh"
    """A static receiver at ``llh = [lat_deg, lon_deg, h_m]``."""
    STATIC_ECEF = "static_ecef"
    """A static receiver at ``xyz = [x_m, y_m, z_m]`` (ECEF)."""
    SKYFACTOR = "skyfactor"
    """The simulator's ``truth/trajectory.csv`` (header row; see ARCHITECTURE.md)."""


@dataclass(frozen=True)
class TruthConfig:
    """``[truth]``: where the reference trajectory (and optionally the signal truth) is."""

    format: TruthFormat
    """File format."""
    path: Path | None = None
    """Trajectory file (absolute) for the file formats."""
    llh_deg: tuple[float, float, float] | None = None
    """Static position ``(lat_deg, lon_deg, h_m)`` for ``static_llh``."""
    xyz_m: tuple[float, float, float] | None = None
    """Static ECEF position [m] for ``static_ecef``."""
    signals: Path | None = None
    """Signal truth file (``week,tow,sat,class,extra_delay_m,...``), when the recording has one."""
    tolerance_s: float = 0.1
    """A truth sample matches an epoch when within this [s] (receiver epochs may be stamped x.997 s)."""


class GnssSource(StrEnum):
    """``[gnss] source``: where the GNSS observations come from."""

    RINEX = "rinex"
    """The RINEX observation file ``[dataset] obs`` (the default)."""
    BAG = "bag"
    """``ublox_msgs/RxmRAWX`` messages in a ROS bag (:mod:`.bag_gnss`)."""


@dataclass(frozen=True)
class GnssConfig:
    """``[gnss]``: the source of the GNSS observations (navigation data always comes from ``[dataset] nav``)."""

    source: GnssSource = GnssSource.RINEX
    """RINEX file or bag."""
    bag: Path | None = None
    """The bag with the raw measurements (absolute; ``[gnss] bag``, default the ``[sensors]`` bag)."""
    topic: str = DEFAULT_RAWX_TOPIC
    """Topic of the ``ublox_msgs/RxmRAWX`` messages (default the u-blox driver's)."""


@dataclass(frozen=True)
class TopicsConfig:
    """``[sensors.topics]``: bag topics of the sensors."""

    image: str = "/camera/image_color/compressed"
    """Sky camera images (``sensor_msgs/CompressedImage`` or ``sensor_msgs/Image``)."""
    points: str = "/velodyne_points"
    """LiDAR scans (``sensor_msgs/PointCloud2``)."""
    imu: str = "/imu/data"
    """AHRS orientation (``sensor_msgs/Imu``), body in ENU."""


DEFAULT_TOPICS = TopicsConfig()
"""The default topics (UrbanNav / the simulator)."""


@dataclass(frozen=True)
class SensorsConfig:
    """``[sensors]``: the bag and how its messages are matched to GNSS epochs."""

    bag: Path
    """ROS1 ``.bag`` file or ROS2 bag folder (absolute)."""
    tolerance_s: float = 0.5
    """An image / scan matches an epoch when its stamp is within this of it [s]."""
    imu_tolerance_s: float = 0.1
    """An orientation matches an epoch when within this of it [s]."""
    stamp_offset_s: float = 0.0
    """Added to every message stamp (UTC UNIX seconds) before the leap-second conversion [s]."""
    topics: TopicsConfig = DEFAULT_TOPICS
    """Bag topics."""


@dataclass(frozen=True)
class CameraConfig:
    """``[camera]``: the sky camera's model and mount."""

    model: CameraModel
    """Projection model at the image resolution in the bag."""
    mount: CameraMount
    """Rotation, tilt and handedness of the camera on the vehicle."""
    sky_model: str = "urban"
    """Sky model for this camera's images (one of :data:`skyfactor.perception.sky.SKY_MODEL_NAMES`)."""


_IDENTITY4 = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0))


@dataclass(frozen=True)
class LidarConfig:
    """The LiDAR's extrinsics (``[lidar] T_body_lidar`` or ``[extrinsics] lidar_m, lidar_yaw_deg``)."""

    T_body_lidar: tuple[tuple[float, ...], ...] = _IDENTITY4
    """4 x 4 rigid transform taking LiDAR points to the body frame (x right, y forward, z up)."""

    @property
    def matrix(self) -> FloatArray:
        """``T_body_lidar`` as a (4, 4) array."""
        return np.array(self.T_body_lidar, dtype=np.float64)


@dataclass(frozen=True)
class ImuConfig:
    """``[imu]``: how the heading is read from the orientation quaternion."""

    forward_axis: str = "y"
    """Body axis pointing forward: ``y`` (skyfactor: x right, y forward) or ``x`` (ROS REP-103)."""
    heading_offset_deg: float = 0.0
    """Added to the heading read from the orientation [deg]."""
    heading_noise_deg: float | None = None
    """Noise of the AHRS heading [deg] (``[imu] heading_noise_deg``; None: not given). The pipeline's heading
    sigma starts from it."""
    gravity_mps2: float | None = None
    """Local gravity [m/s^2] (``[imu] gravity_mps2``; None: the GNSS/INS window takes the WGS-84 normal gravity)."""
    gyro_noise_dps_rthz: float | None = None
    """Gyro white-noise density [deg/s/sqrt(Hz)] (``[imu] gyro_noise_dps_rthz``; None: the INS default)."""
    accel_noise_mps2_rthz: float | None = None
    """Accelerometer white-noise density [m/s^2/sqrt(Hz)] (``[imu] accel_noise_mps2_rthz``; None: the default)."""


@dataclass(frozen=True)
class DatasetConfig:
    """A loaded ``dataset.toml``: every path absolute."""

    name: str
    """Dataset name (result folders carry it)."""
    source: Path
    """The dataset file."""
    obs: Path
    """RINEX observation file (the bag with ``[gnss] source = "bag"``)."""
    nav: tuple[Path, ...]
    """RINEX navigation files."""
    systems: tuple[str, ...] = ("G", "C", "E")
    """Constellations used."""
    max_prn: dict[str, int] = field(default_factory=dict)
    """Highest PRN per system beyond RTKLIB's defaults."""
    truth: TruthConfig | None = None
    """Reference trajectory, when given."""
    sensors: SensorsConfig | None = None
    """The sensor bag, when given."""
    camera: CameraConfig | None = None
    """Sky camera model, when given."""
    lidar: LidarConfig = LidarConfig()
    """LiDAR extrinsics."""
    imu: ImuConfig = ImuConfig()
    """Heading convention."""
    antenna_body_m: tuple[float, float, float] | None = None
    """GNSS antenna in the body frame [m] (``[extrinsics] gnss_antenna_m``); None: at the LiDAR origin."""
    imu_body_m: tuple[float, float, float] | None = None
    """IMU in the body frame [m] (``[extrinsics] imu_m``); None: not given (the GNSS/INS window then puts the
    IMU at the antenna)."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Free metadata of ``[dataset]`` (``simulated``, ``seed``, ``scene``)."""
    gnss: GnssConfig = GnssConfig()
    """Source of the observations; with ``source = "bag"``, ``obs`` is the bag."""

    @property
    def topics(self) -> TopicsConfig:
        """The bag topics (defaults without ``[sensors]``)."""
        return DEFAULT_TOPICS if self.sensors is None else self.sensors.topics

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (for ``config.json``)."""
        out: dict[str, Any] = {
            "name": self.name,
            "source": str(self.source),
            "obs": str(self.obs),
            "nav": [str(p) for p in self.nav],
            "systems": list(self.systems),
            "max_prn": dict(self.max_prn),
            "meta": {
                k: v if isinstance(v, str | int | float | bool) else str(v) for k, v in self.meta.items()
            },
        }
        if self.gnss.source is GnssSource.BAG:
            out["gnss"] = {
                "source": self.gnss.source.value,
                "bag": str(self.gnss.bag),
                "topic": self.gnss.topic,
            }
        if self.truth is not None:
            t = self.truth
            out["truth"] = {
                "format": t.format.value,
                "path": None if t.path is None else str(t.path),
                "llh_deg": None if t.llh_deg is None else list(t.llh_deg),
                "xyz_m": None if t.xyz_m is None else list(t.xyz_m),
                "signals": None if t.signals is None else str(t.signals),
                "tolerance_s": t.tolerance_s,
            }
        if self.sensors is not None:
            s = self.sensors
            out["sensors"] = {
                "bag": str(s.bag),
                "tolerance_s": s.tolerance_s,
                "imu_tolerance_s": s.imu_tolerance_s,
                "stamp_offset_s": s.stamp_offset_s,
                "topics": {"image": s.topics.image, "points": s.topics.points, "imu": s.topics.imu},
            }
            out["lidar"] = {"T_body_lidar": [list(r) for r in self.lidar.T_body_lidar]}
            out["imu"] = {
                "forward_axis": self.imu.forward_axis,
                "heading_offset_deg": self.imu.heading_offset_deg,
                "heading_noise_deg": self.imu.heading_noise_deg,
                "gravity_mps2": self.imu.gravity_mps2,
                "gyro_noise_dps_rthz": self.imu.gyro_noise_dps_rthz,
                "accel_noise_mps2_rthz": self.imu.accel_noise_mps2_rthz,
            }
            out["antenna_body_m"] = None if self.antenna_body_m is None else list(self.antenna_body_m)
            out["imu_body_m"] = None if self.imu_body_m is None else list(self.imu_body_m)
        if self.camera is not None:
            out["camera"] = {
                "model": repr(self.camera.model),
                "mount": repr(self.camera.mount),
                "sky_model": self.camera.sky_model,
            }
        return out
