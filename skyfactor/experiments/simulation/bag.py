"""The sensor bag: ROS1 (rosbags, ``Stores.ROS1_NOETIC``) with the camera, LiDAR and IMU topics (and with the
scene's ``[gnss] bag_rawx`` the GNSS observations as ``ublox_msgs/RxmRAWX``).

Header stamps are UTC-based unix time (GPST minus the leap seconds). Topics, types and frames are in
:data:`TOPICS`.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...gnss.time import gps_to_unix
from .lidar import scan
from .render import Renderer, sun_direction_enu

if TYPE_CHECKING:
    from .gnss_sim import GnssRecording
    from .simulator import Simulator

__all__ = ["FRAMES", "TOPICS", "write_sensor_bag"]

TOPICS = {
    "image": ("/camera/image_color/compressed", "sensor_msgs/msg/CompressedImage"),
    "points": ("/velodyne_points", "sensor_msgs/msg/PointCloud2"),
    "imu": ("/imu/data", "sensor_msgs/msg/Imu"),
}
"""Role -> (topic, message type)."""

FRAMES = {"image": "camera", "points": "velodyne", "imu": "imu"}
"""Role -> header frame_id."""

_POINT_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("ring", "<u2")])


def _stamp(types: dict[str, Any], unix_s: float) -> tuple[Any, int]:
    ns = round(unix_s * 1e9)
    return types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), ns


def write_sensor_bag(sim: Simulator, rec: GnssRecording, path: Path) -> tuple[Path, dict[str, float]]:
    """Render images, scan the LiDAR, sample the IMU and write them all to ``path`` (overwritten)."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    types = ts.types
    header_t = types["std_msgs/msg/Header"]
    vec3 = types["geometry_msgs/msg/Vector3"]
    quat = types["geometry_msgs/msg/Quaternion"]
    field_t = types["sensor_msgs/msg/PointField"]
    scene = sim.scene
    t_last = float(rec.t_rel_s[-1])
    start_utc = scene.start_utc
    sun = sun_direction_enu(start_utc, float(sim.origin_llh[0]), float(sim.origin_llh[1]))
    renderer = Renderer(sim.world, scene.camera, sun, sim.rngs["camera"], sim.calibration)
    cal = sim.calibration
    lidar_true = replace(
        scene.lidar,
        yaw_deg=scene.lidar.yaw_deg + cal.lidar_yaw_deg,
        offset_m=(
            scene.lidar.offset_m[0] + cal.lidar_offset_m[0],
            scene.lidar.offset_m[1] + cal.lidar_offset_m[1],
            scene.lidar.offset_m[2] + cal.lidar_offset_m[2],
        ),
    )  # the LiDAR as mounted; dataset.toml gives the calibrated extrinsics
    imu = sim.imu()
    timing = {"render": 0.0, "lidar": 0.0, "bag_write": 0.0}

    def frame_times(rate_hz: float) -> np.ndarray:
        # sensor frames at their own whole periods from the start, up to the one nearest the last GNSS epoch
        # (whose stamp may be a few ms off the second)
        return np.arange(0.0, round(t_last * rate_hz) / rate_hz + 1e-9, 1.0 / rate_hz)

    cam_t = frame_times(scene.camera.rate_hz)
    lid_t = frame_times(scene.lidar.rate_hz)
    imu_keep = imu.t_s <= t_last + 1.0 - 0.5 / scene.imu.rate_hz
    events: list[tuple[float, int, int]] = [(float(t), 0, j) for j, t in enumerate(cam_t)]
    events += [(float(t), 1, j) for j, t in enumerate(lid_t)]
    events += [(float(imu.t_s[j]), 2, int(j)) for j in np.flatnonzero(imu_keep)]
    rawx: list[tuple[int, Any]] = []
    if scene.gnss.bag_rawx:  # the observations of obs.rnx (written before the bag) as u-blox raw messages
        from ...gnss.rinex_obs import read_obs
        from ..datasets.bag_gnss import rawx_messages

        obs = read_obs(path.parent / "obs.rnx")
        rawx = rawx_messages(obs)
        events += [(float(obs.tow_s[j] - sim.tow0_s), 3, j) for j in range(obs.n_epochs)]
    events.sort()
    fields = [
        field_t(name="x", offset=0, datatype=7, count=1),
        field_t(name="y", offset=4, datatype=7, count=1),
        field_t(name="z", offset=8, datatype=7, count=1),
        field_t(name="intensity", offset=12, datatype=7, count=1),
        field_t(name="ring", offset=16, datatype=4, count=1),
    ]
    seq = {0: 0, 1: 0, 2: 0}
    if path.exists():
        path.unlink()
    cam_offset = np.asarray(scene.camera.offset_m)
    with Writer(path) as writer:
        conns = {
            k: writer.add_connection(TOPICS[role][0], TOPICS[role][1], typestore=ts)
            for k, role in enumerate(("image", "points", "imu"))
        }
        if rawx:
            from ..datasets.ublox_msgs import DEFAULT_RAWX_TOPIC, RAWX_TYPE, ublox_typestore

            ts_u = ublox_typestore()
            conns[3] = writer.add_connection(DEFAULT_RAWX_TOPIC, RAWX_TYPE, typestore=ts_u)
        for t_rel, kind, j in events:
            if kind == 3:
                writer.write(conns[3], rawx[j][0], ts_u.serialize_ros1(rawx[j][1], RAWX_TYPE))
                continue
            unix = float(gps_to_unix(rec.week, sim.tow0_s + t_rel)[0])
            stamp, ns = _stamp(types, unix)
            role = ("image", "points", "imu")[kind]
            header = header_t(seq=seq[kind], stamp=stamp, frame_id=FRAMES[role])
            seq[kind] += 1
            if kind == 0:
                t0 = time.perf_counter()
                st = sim.trajectory.at(t_rel)
                psi = float(st.heading_rad[0])
                s, c = math.sin(psi), math.cos(psi)
                ground = st.p_enu_m[0] * np.array([1.0, 1.0, 0.0])
                offset_enu = cam_offset[0] * np.array([c, -s, 0.0]) + cam_offset[1] * np.array([s, c, 0.0])
                p_cam = ground + offset_enu + np.array([0.0, 0.0, cam_offset[2]])
                rgb = renderer.render(p_cam, psi, t_rel)
                data = renderer.encode_jpeg(rgb)
                timing["render"] += time.perf_counter() - t0
                msg = types["sensor_msgs/msg/CompressedImage"](
                    header=header, format="jpeg", data=np.frombuffer(data, dtype=np.uint8)
                )
            elif kind == 1:
                t0 = time.perf_counter()
                st = sim.trajectory.at(t_rel)
                ground = st.p_enu_m[0] * np.array([1.0, 1.0, 0.0])
                sc = scan(sim.world, lidar_true, ground, float(st.heading_rad[0]), t_rel, sim.rngs["lidar"])
                arr = np.zeros(sc.ring.shape[0], dtype=_POINT_DTYPE)
                arr["x"], arr["y"], arr["z"] = sc.xyz_m[:, 0], sc.xyz_m[:, 1], sc.xyz_m[:, 2]
                arr["intensity"], arr["ring"] = sc.intensity, sc.ring
                timing["lidar"] += time.perf_counter() - t0
                msg = types["sensor_msgs/msg/PointCloud2"](
                    header=header,
                    height=1,
                    width=int(arr.shape[0]),
                    fields=fields,
                    is_bigendian=False,
                    point_step=_POINT_DTYPE.itemsize,
                    row_step=_POINT_DTYPE.itemsize * int(arr.shape[0]),
                    data=np.frombuffer(arr.tobytes(), dtype=np.uint8),
                    is_dense=True,
                )
            else:
                q = imu.quat_xyzw[j]
                g = imu.gyro_radps[j]
                a = imu.accel_mps2[j]
                hs = math.radians(scene.imu.heading_noise_deg) ** 2
                at = math.radians(scene.imu.attitude_noise_deg) ** 2
                msg = types["sensor_msgs/msg/Imu"](
                    header=header,
                    orientation=quat(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
                    orientation_covariance=np.diag([at, at, hs]).reshape(-1).astype(np.float64),
                    angular_velocity=vec3(x=float(g[0]), y=float(g[1]), z=float(g[2])),
                    angular_velocity_covariance=np.eye(3).reshape(-1)
                    * math.radians(scene.imu.gyro_noise_dps) ** 2,
                    linear_acceleration=vec3(x=float(a[0]), y=float(a[1]), z=float(a[2])),
                    linear_acceleration_covariance=np.eye(3).reshape(-1) * scene.imu.accel_noise_mps2**2,
                )
            t0 = time.perf_counter()
            writer.write(conns[kind], ns, ts.serialize_ros1(msg, TOPICS[role][1]))
            timing["bag_write"] += time.perf_counter() - t0
    return path, timing
