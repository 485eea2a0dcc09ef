"""The raw IMU of the sensor bag (``[sensors.topics] imu``, ``sensor_msgs/Imu``) for the GNSS/INS window.

:func:`read_imu` reads every message of the IMU topic: header stamp (UTC UNIX seconds, ``stamp_offset_s``
added, leap seconds applied: absolute GPS seconds), angular velocity and linear acceleration, rotated into
skyfactor's body axes (x right, y forward, z up) from the bag's (``[imu] forward_axis``: ``y`` as skyfactor,
``x`` REP-103 x forward, y left, z up). It never raises for a bad bag: what was wrong is the result's
``problem`` (nothing usable: the GNSS-only methods still run) or its ``notes`` (samples left out, named by
topic and time):

- no ``[sensors]``, no bag, no such topic, a topic of another message type: ``problem``;
- a sample with a NaN / infinite rate or force, or one that does not deserialise: dropped, counted in a note
  with the time of the first;
- stamps going backwards (a sample stamped before the one logged before it) and duplicate stamps: the samples
  are sorted by stamp and duplicates dropped, counted in a note with the time of the first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .time_match import ros_stamp_to_gps_s

if TYPE_CHECKING:
    from ...estimation.ins import ImuData
    from .config import DatasetConfig

__all__ = ["IMU_MSGTYPES", "ImuRead", "read_imu", "read_imu_bag"]

FloatArray = npt.NDArray[np.float64]

IMU_MSGTYPES = ("sensor_msgs/msg/Imu", "sensor_msgs/Imu")
"""Message types accepted on the IMU topic (rosbags' ROS2-style name and the ROS1 one)."""


@dataclass(frozen=True)
class ImuRead:
    """What :func:`read_imu` found: the samples (None when nothing usable) and what was wrong."""

    data: ImuData | None
    """The usable samples, body axes, absolute GPS time; None when there are none."""
    problem: str
    """Why there is no data ('' when there is)."""
    notes: tuple[str, ...] = ()
    """Samples left out or reordered, gaps, named by topic and GPS time."""


def _gps_label(t_gps_s: float) -> str:
    week = int(t_gps_s // 604800.0)
    return f"GPS week {week} tow {t_gps_s - week * 604800.0:.3f} s"


def _to_body(xyz: FloatArray, forward_axis: str) -> FloatArray:
    """(N, 3) vectors of the bag's IMU axes in skyfactor's body axes (x right, y forward, z up)."""
    if forward_axis == "y":
        return xyz
    # REP-103: x forward, y left, z up -> right = -y, forward = x
    return np.stack([-xyz[:, 1], xyz[:, 0], xyz[:, 2]], axis=1)


def read_imu(config: DatasetConfig, gap_report_s: float = 0.05) -> ImuRead:
    """The IMU samples of the dataset's bag (see the module docstring); gaps over ``gap_report_s`` are noted."""
    if config.sensors is None:
        return ImuRead(None, "no [sensors] bag in the dataset")
    return read_imu_bag(
        config.sensors.bag,
        config.topics.imu,
        config.sensors.stamp_offset_s,
        config.imu.forward_axis,
        gap_report_s,
    )


def read_imu_bag(
    bag: Path,
    topic: str = "/imu/data",
    stamp_offset_s: float = 0.0,
    forward_axis: str = "y",
    gap_report_s: float = 0.05,
) -> ImuRead:
    """The IMU samples on ``topic`` of the ROS1 / ROS2 bag ``bag`` (see the module docstring).

    ``stamp_offset_s`` is added to the header stamps (UTC UNIX seconds); ``forward_axis`` the bag's forward
    IMU axis (``y`` skyfactor body, ``x`` REP-103).
    """
    from ...estimation.ins import ImuData

    bag = Path(bag)
    if not bag.exists():
        return ImuRead(None, f"{bag}: bag not found")
    from rosbags.highlevel import AnyReader

    notes: list[str] = []
    try:
        reader = AnyReader([bag])
        reader.open()
    except Exception as exc:  # rosbags raises several unrelated types for broken files
        return ImuRead(None, f"{bag}: cannot open the bag ({exc})")
    try:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            topics = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
            return ImuRead(None, f"{bag}: no IMU topic {topic} (topics: {topics}); set [sensors.topics] imu")
        wrong = sorted({c.msgtype for c in conns if c.msgtype not in IMU_MSGTYPES})
        if wrong:
            return ImuRead(None, f"{bag}: IMU topic {topic} carries {', '.join(wrong)}, not sensor_msgs/Imu")
        off = stamp_offset_s
        stamps: list[float] = []
        rows: list[tuple[float, float, float, float, float, float]] = []
        n_bad, first_bad = 0, math.nan
        try:
            for conn, t_ns, raw in reader.messages(connections=conns):
                try:
                    msg: Any = reader.deserialize(raw, conn.msgtype)
                    st = msg.header.stamp
                    sec = getattr(st, "sec", getattr(st, "secs", 0))
                    nsec = getattr(st, "nanosec", getattr(st, "nsecs", 0))
                    s = float(sec) + float(nsec) * 1e-9
                    w, a = msg.angular_velocity, msg.linear_acceleration
                    row = (float(w.x), float(w.y), float(w.z), float(a.x), float(a.y), float(a.z))
                except Exception:  # a corrupt message: counted, left out
                    n_bad += 1
                    if math.isnan(first_bad):
                        first_bad = t_ns * 1e-9 + off
                    continue
                s = (s if s > 0.0 else t_ns * 1e-9) + off
                if not all(math.isfinite(v) for v in row) or not math.isfinite(s):
                    n_bad += 1
                    if math.isnan(first_bad):
                        first_bad = s
                    continue
                stamps.append(s)
                rows.append(row)
        except Exception as exc:  # a truncated bag: keep what was read
            notes.append(f"{bag}: IMU topic {topic}: reading stopped early ({exc}); later samples missing")
    finally:
        reader.close()
    if n_bad:
        t_bad = float(ros_stamp_to_gps_s([first_bad])[0])
        notes.append(
            f"{bag}: IMU topic {topic}: {n_bad} sample(s) with NaN / inf values or undecodable left out "
            f"(first at {_gps_label(t_bad)})"
        )
    if not rows:
        return ImuRead(None, f"{bag}: IMU topic {topic} has no usable sample", tuple(notes))
    t = ros_stamp_to_gps_s(stamps)
    vals = np.asarray(rows, dtype=np.float64)
    back = np.flatnonzero(np.diff(t) <= 0.0)
    if back.size:
        n_dup = int(np.count_nonzero(np.diff(t) == 0.0))
        notes.append(
            f"{bag}: IMU topic {topic}: {back.size} sample(s) stamped at or before the one logged before them "
            f"(stamps going backwards or repeated; first at {_gps_label(float(t[back[0] + 1]))}); sorted by "
            f"stamp, {n_dup} duplicate(s) dropped"
        )
        order = np.argsort(t, kind="stable")
        t, vals = t[order], vals[order]
        keep = np.concatenate([[True], np.diff(t) > 0.0])
        t, vals = t[keep], vals[keep]
    gaps = np.flatnonzero(np.diff(t) > gap_report_s)
    if gaps.size:
        k = int(gaps[np.argmax(np.diff(t)[gaps])])
        notes.append(
            f"{bag}: IMU topic {topic}: {gaps.size} gap(s) longer than {gap_report_s:g} s, the longest "
            f"{t[k + 1] - t[k]:.3f} s after {_gps_label(float(t[k]))} (bridged by the INS)"
        )
    axis = forward_axis
    data = ImuData(
        t,
        np.ascontiguousarray(_to_body(vals[:, :3], axis)),
        np.ascontiguousarray(_to_body(vals[:, 3:], axis)),
    )
    return ImuRead(data, "", tuple(notes))
