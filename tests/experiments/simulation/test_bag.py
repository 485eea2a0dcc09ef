"""The simulator's sensor bag (``simulation/bag.py``): a short bag written, read back with the dataset reader
(:class:`skyfactor.experiments.datasets.SensorBag`): topics, message counts, stamps and frames."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from skyfactor.experiments.datasets import FrameStatus, SensorBag, load_dataset
from skyfactor.experiments.simulation import Simulator
from skyfactor.experiments.simulation.bag import FRAMES, TOPICS, write_sensor_bag
from skyfactor.gnss.time import gps_to_unix

if TYPE_CHECKING:
    from skyfactor.experiments.simulation.gnss_sim import GnssRecording
    from skyfactor.experiments.simulation.scene import Scene

EPOCHS = 3


@pytest.fixture(scope="module")
def short_bag(
    small_canyon_scene: Scene, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Simulator, GnssRecording, Path]:
    """A 3-epoch drive (seed 5) and its bag written by :func:`write_sensor_bag`; (simulator, recording, bag)."""
    sim = Simulator(small_canyon_scene, EPOCHS, seed=5)
    rec = sim.run_gnss()
    path, timing = write_sensor_bag(sim, rec, tmp_path_factory.mktemp("bag") / "s.bag")
    assert set(timing) == {"render", "lidar", "bag_write"} and all(v >= 0.0 for v in timing.values())
    return sim, rec, path


def test_topics_counts_and_stamps(short_bag: tuple[Simulator, GnssRecording, Path]) -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    sim, rec, path = short_bag
    scene = sim.scene
    stamps: dict[str, list[int]] = {}
    types: dict[str, str] = {}
    frames: dict[str, set[str]] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS1_NOETIC)) as reader:
        for conn, t_ns, raw in reader.messages():
            msg: Any = reader.deserialize(raw, conn.msgtype)
            stamps.setdefault(conn.topic, []).append(t_ns)
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t_ns  # log time = header stamp
            types[conn.topic] = conn.msgtype
            frames.setdefault(conn.topic, set()).add(msg.header.frame_id)
    assert types == {topic: msgtype for topic, msgtype in TOPICS.values()}
    assert frames == {TOPICS[role][0]: {FRAMES[role]} for role in TOPICS}
    span_s = float(rec.t_rel_s[-1])
    assert len(stamps[TOPICS["image"][0]]) == round(span_s * scene.camera.rate_hz) + 1
    assert len(stamps[TOPICS["points"][0]]) == round(span_s * scene.lidar.rate_hz) + 1
    n_imu = len(stamps[TOPICS["imu"][0]])
    assert abs(n_imu - (span_s + 1.0) * scene.imu.rate_hz) <= 1  # the IMU runs to the end of the last second
    # stamps are UTC unix time (GPST minus the leap seconds) of the sensors' own frame times, whole periods
    # from the start of the recording (the GNSS epochs may be stamped a few ms off them), in order
    first = float(gps_to_unix(rec.week, sim.tow0_s)[0])
    cam_s = np.array(stamps[TOPICS["image"][0]]) / 1e9
    np.testing.assert_allclose(cam_s, first + np.arange(cam_s.size) / scene.camera.rate_hz, rtol=0, atol=1e-6)
    for topic, ns in stamps.items():
        assert ns == sorted(ns), topic


def test_the_dataset_reader_matches_every_epoch(
    short_bag: tuple[Simulator, GnssRecording, Path], simulated_dataset: Path
) -> None:
    sim, rec, path = short_bag
    cfg = load_dataset(simulated_dataset)  # the simulator's own dataset.toml, pointed at this bag
    assert cfg.sensors is not None
    cfg = replace(cfg, sensors=replace(cfg.sensors, bag=path))
    week = np.full(EPOCHS, rec.week)
    with SensorBag(cfg, week, rec.tow_s) as bag:
        ix = bag.index
        assert ix.image_status == ix.scan_status == ix.heading_status == (FrameStatus.OK,) * EPOCHS
        # each epoch's frame is the one of the sensors' whole second; the epoch stamps are off it by the
        # receiver's stamp offset (canyon scenes: -3..+1 ms, as the Hong Kong u-blox)
        offset_s = rec.tow_s - sim.tow0_s - np.round(rec.tow_s - sim.tow0_s)
        np.testing.assert_allclose(ix.image_dt_s, -offset_s, atol=1e-5)
        np.testing.assert_allclose(ix.scan_dt_s, -offset_s, atol=1e-5)
        assert np.all(np.abs(offset_s) <= 0.003 + 1e-9)
        # the AHRS heading is the drive's heading plus the IMU's constant bias (3 deg, of a random sign) and
        # its noise (0.5 deg)
        truth = sim.trajectory.at(np.asarray(rec.t_rel_s)).heading_rad
        d_deg = np.degrees(np.angle(np.exp(1j * (ix.heading_rad - truth))))
        imu = sim.scene.imu
        assert np.all(np.abs(np.abs(d_deg) - imu.heading_bias_deg) < 5 * imu.heading_noise_deg)
        assert len(set(np.sign(d_deg))) == 1  # one bias for the whole drive
        for frame in bag.frames():
            assert frame.note == ""
            assert frame.image is not None and frame.image.shape == (128, 128, 3)
            assert frame.scan is not None and frame.scan.shape[0] > 100 and frame.scan.shape[1] >= 4
            assert np.all(np.hypot(frame.scan[:, 0], frame.scan[:, 1]) < sim.scene.lidar.max_range_m + 1.0)
