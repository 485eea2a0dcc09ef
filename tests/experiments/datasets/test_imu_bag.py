"""The raw IMU of the sensor bag: samples in body axes and GPS time; bad bags named by topic and time."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from skyfactor.errors import InputFileError
from skyfactor.experiments.datasets import load_dataset
from skyfactor.experiments.datasets.imu import read_imu
from skyfactor.experiments.datasets.time_match import ros_stamp_to_gps_s

T0_UNIX = 1562898600.0  # 2019-07-12 02:30 UTC
MakeDataset = Callable[[str], Path]  # the minimal_dataset fixture


def write_imu_bag(
    path: Path,
    samples: Sequence[tuple[float, tuple[float, ...]]],
    topic: str = "/imu/data",
    msgtype: str = "sensor_msgs/msg/Imu",
) -> None:
    """(UTC unix stamp, (gx, gy, gz, ax, ay, az)) samples on ``topic``, logged in the order given."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    path.unlink(missing_ok=True)
    ts = get_typestore(Stores.ROS1_NOETIC)
    t = ts.types
    with Writer(path) as w:
        conn = w.add_connection(topic, msgtype, typestore=ts)
        for k, (st, v) in enumerate(samples):
            ns = round(st * 1e9)
            stamp = t["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            header = t["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="imu")
            if msgtype.endswith("Imu"):
                vec = t["geometry_msgs/msg/Vector3"]
                msg = t["sensor_msgs/msg/Imu"](
                    header=header,
                    orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                    orientation_covariance=np.zeros(9),
                    angular_velocity=vec(x=v[0], y=v[1], z=v[2]),
                    angular_velocity_covariance=np.zeros(9),
                    linear_acceleration=vec(x=v[3], y=v[4], z=v[5]),
                    linear_acceleration_covariance=np.zeros(9),
                )
            else:
                msg = t["std_msgs/msg/String"](data="not an imu")
            w.write(conn, ns + k, ts.serialize_ros1(msg, msgtype))  # log time strictly increasing


def _dataset(minimal_dataset: MakeDataset, extra: str = "") -> Path:
    return minimal_dataset(f'[sensors]\nbag = "imu.bag"\n{extra}')


def _steady(n: int = 50, dt: float = 0.01) -> list[tuple[float, tuple[float, ...]]]:
    return [(T0_UNIX + k * dt, (0.01, 0.02, -0.1, 0.3, 0.5, 9.8)) for k in range(n)]


def test_samples_in_body_axes_and_gps_time(minimal_dataset: MakeDataset) -> None:
    p = _dataset(minimal_dataset)
    write_imu_bag(p.parent / "imu.bag", _steady())
    got = read_imu(load_dataset(p))
    assert got.problem == "" and got.notes == () and got.data is not None
    assert got.data.n == 50
    assert got.data.t_s[0] == pytest.approx(float(ros_stamp_to_gps_s([T0_UNIX])[0]))
    np.testing.assert_allclose(np.diff(got.data.t_s), 0.01, atol=1e-6)
    np.testing.assert_allclose(got.data.gyro_radps[0], [0.01, 0.02, -0.1])
    np.testing.assert_allclose(got.data.accel_mps2[0], [0.3, 0.5, 9.8])


def test_rep103_axes_are_turned_into_body_axes(minimal_dataset: MakeDataset) -> None:
    p = _dataset(minimal_dataset, '[imu]\nforward_axis = "x"\n')
    write_imu_bag(p.parent / "imu.bag", _steady(5))
    data = read_imu(load_dataset(p)).data
    assert data is not None
    np.testing.assert_allclose(data.accel_mps2[0], [-0.5, 0.3, 9.8])  # right = -left, forward = x


def test_missing_topic_and_wrong_type_are_problems_naming_the_topic(minimal_dataset: MakeDataset) -> None:
    p = _dataset(minimal_dataset)
    write_imu_bag(p.parent / "imu.bag", _steady(3), topic="/xsens/imu")
    got = read_imu(load_dataset(p))
    assert got.data is None and "no IMU topic /imu/data (topics: /xsens/imu)" in got.problem
    write_imu_bag(p.parent / "imu.bag", _steady(3), msgtype="std_msgs/msg/String")
    got = read_imu(load_dataset(p))
    assert got.data is None and "IMU topic /imu/data carries std_msgs/msg/String" in got.problem
    (p.parent / "imu.bag").unlink()
    assert "bag not found" in read_imu(load_dataset(p)).problem


def test_nan_samples_are_dropped_and_named(minimal_dataset: MakeDataset) -> None:
    p = _dataset(minimal_dataset)
    s = _steady(20)
    s[7] = (s[7][0], (np.nan, 0.0, 0.0, 0.0, 0.0, 9.8))
    write_imu_bag(p.parent / "imu.bag", s)
    got = read_imu(load_dataset(p))
    assert got.data is not None and got.data.n == 19
    (note,) = got.notes
    week_tow = ros_stamp_to_gps_s([s[7][0]])[0] % 604800.0
    assert "IMU topic /imu/data: 1 sample(s) with NaN / inf" in note and f"tow {week_tow:.3f} s" in note


def test_stamps_going_backwards_are_sorted_and_reported(minimal_dataset: MakeDataset) -> None:
    p = _dataset(minimal_dataset)
    s = _steady(20)
    s[10], s[11] = s[11], s[10]  # logged out of order
    s.insert(15, s[14])  # a repeated stamp
    write_imu_bag(p.parent / "imu.bag", s)
    got = read_imu(load_dataset(p))
    assert got.data is not None and got.data.n == 20 and np.all(np.diff(got.data.t_s) > 0.0)
    assert any("stamps going backwards or repeated" in n and "1 duplicate(s) dropped" in n for n in got.notes)


def test_gaps_are_reported(minimal_dataset: MakeDataset) -> None:
    p = _dataset(minimal_dataset)
    s = _steady(10) + [(T0_UNIX + 0.5 + 0.01 * k, (0.0, 0.0, 0.0, 0.0, 0.0, 9.8)) for k in range(10)]
    write_imu_bag(p.parent / "imu.bag", s)
    got = read_imu(load_dataset(p))
    assert any("1 gap(s) longer than 0.05 s, the longest 0.410 s" in n for n in got.notes), got.notes


def test_dataset_imu_keys_for_the_ins(minimal_dataset: MakeDataset) -> None:
    p = minimal_dataset(
        "[imu]\ngravity_mps2 = 9.7876\ngyro_noise_dps_rthz = 0.03\naccel_noise_mps2_rthz = 0.0008\n"
        "[extrinsics]\ngnss_antenna_m = [0.0, 0.0, 1.9]\nimu_m = [0.1, 0.2, 1.0]\n"
    )
    cfg = load_dataset(p)
    assert cfg.imu.gravity_mps2 == 9.7876 and cfg.imu.gyro_noise_dps_rthz == 0.03
    assert cfg.imu.accel_noise_mps2_rthz == 0.0008 and cfg.imu_body_m == (0.1, 0.2, 1.0)
    bad = minimal_dataset("[imu]\ngravity_mps2 = 98.1\n")
    with pytest.raises(InputFileError, match=r"dataset.toml:5: \[imu\] gravity_mps2"):
        load_dataset(bad)
