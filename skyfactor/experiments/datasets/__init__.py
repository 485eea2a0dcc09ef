"""Datasets: ``dataset.toml`` settings and loader, the data root, truth readers and the sensor-bag reader.

Modules: :mod:`.config` (the settings dataclasses), :mod:`.loader` (``load_dataset``), :mod:`.toml_doc`
(checked TOML access), :mod:`.data_root` (``$SKYFACTOR_DATA``), :mod:`.truth` (trajectory and signal truth),
:mod:`.time_match` (GPS seconds and nearest matching), :mod:`.bag` (the sensor bag) and :mod:`.bag_gnss`
(raw u-blox measurements in a bag, message definitions in :mod:`.ublox_msgs`). Re-exports their
public names. Cheap to import: rosbags, cv2 and open3d are imported only where a bag is opened or a
message decoded.
"""

from .bag import FrameStatus, SensorBag, SensorFrame, SensorIndex, decode_image, heading_from_quaternion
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
from .data_root import DATA_ENV, data_root, data_root_candidates, expand_data_path
from .loader import load_dataset
from .time_match import abs_gps_s, match_nearest, ros_stamp_to_gps_s
from .truth import SIGNAL_COLUMNS, TRAJECTORY_COLUMNS, SignalTruth, Truth, read_signal_truth, read_truth

__all__ = [
    "DATA_ENV",
    "DEFAULT_TOPICS",
    "SIGNAL_COLUMNS",
    "TRAJECTORY_COLUMNS",
    "CameraConfig",
    "DatasetConfig",
    "FrameStatus",
    "GnssConfig",
    "GnssSource",
    "ImuConfig",
    "LidarConfig",
    "SensorBag",
    "SensorFrame",
    "SensorIndex",
    "SensorsConfig",
    "SignalTruth",
    "TopicsConfig",
    "Truth",
    "TruthConfig",
    "TruthFormat",
    "abs_gps_s",
    "data_root",
    "data_root_candidates",
    "decode_image",
    "expand_data_path",
    "heading_from_quaternion",
    "load_dataset",
    "match_nearest",
    "read_signal_truth",
    "read_truth",
    "ros_stamp_to_gps_s",
]
