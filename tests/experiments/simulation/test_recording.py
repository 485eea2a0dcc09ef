"""A whole recording: files, read-back through rosbags and skyfactor's readers, determinism, the camera
geometry of the rendered images (the import rules: ``tests/test_import_graph.py``)."""

from __future__ import annotations

import csv
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from skyfactor.experiments.simulation import Simulator, load_scene, simulate
from skyfactor.experiments.simulation.gnss_sim import BUDGET_TERMS
from skyfactor.experiments.simulation.render import Renderer, camera_from_settings, sun_direction_enu
from skyfactor.experiments.simulation.scene import CameraSettings
from skyfactor.experiments.simulation.world import StreetAxis, build_world
from skyfactor.perception.camera import PaperCamera, sky_direction_to_pixel


@pytest.fixture(scope="module")
def recording(simulated_recording):  # type: ignore[no-untyped-def]
    """The shared 4-epoch recording of the small canyon (seed 3, ``tests/experiments/conftest.py``)."""
    return simulated_recording


def test_recording_files_and_dataset_toml(recording) -> None:  # type: ignore[no-untyped-def]
    out = recording.out_dir
    for name in (
        "obs.rnx",
        "nav.rnx",
        "sensors.bag",
        "truth/trajectory.csv",
        "truth/signals.csv",
        "dataset.toml",
    ):
        assert (out / name).is_file(), name
    ds = tomllib.loads((out / "dataset.toml").read_text())
    assert ds["dataset"]["obs"] == "obs.rnx" and ds["dataset"]["nav"] == ["nav.rnx"]
    assert ds["truth"]["format"] == "skyfactor" and ds["truth"]["signals"] == "truth/signals.csv"
    assert ds["sensors"]["bag"] == "sensors.bag"
    assert ds["sensors"]["topics"]["image"] == "/camera/image_color/compressed"
    assert ds["camera"]["model"] == "paper" and ds["camera"]["width"] == 128
    with (out / "truth/trajectory.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == "week,tow,lat_deg,lon_deg,h_m,ve_mps,vn_mps,vu_mps,heading_deg".split(",")
    assert len(rows) == 1 + 4
    with (out / "truth/signals.csv").open() as f:
        sig = list(csv.DictReader(f))
    assert list(sig[0])[:9] == "week,tow,sat,class,extra_delay_m,cn0_dbhz,el_deg,az_deg,reflector".split(",")
    assert list(sig[0])[9:] == list(BUDGET_TERMS)  # the per-signal error terms follow the contract's columns
    classes = {r["class"] for r in sig}
    assert classes <= {"los", "nlos", "blocked"} and "nlos" in classes
    for r in sig:
        if r["class"] == "nlos":
            assert float(r["extra_delay_m"]) > 0.0 and r["reflector"].startswith("B")
        else:
            assert float(r["extra_delay_m"]) == 0.0 and r["reflector"] == ""


def test_rinex_reads_back(recording) -> None:  # type: ignore[no-untyped-def]
    from skyfactor.gnss.rinex_nav import read_nav
    from skyfactor.gnss.rinex_obs import read_obs

    out = recording.out_dir
    obs = read_obs(out / "obs.rnx", strict=True)
    nav = read_nav(out / "nav.rnx", strict=True)
    assert obs.n_epochs == 4
    assert set(obs.sat.astype("<U1")) == {"G", "C"}
    assert np.all(np.isfinite(obs.obs["C1C"][obs.sat.astype("<U1") == "G"]))
    assert np.all(np.isfinite(obs.obs["C2I"][obs.sat.astype("<U1") == "C"]))
    assert {"G", "C"} <= set(nav.kepler)
    assert nav.iono_gps is not None and np.any(nav.iono_gps != 0.0)
    with (out / "truth/signals.csv").open() as f:
        received = sum(r["class"] != "blocked" for r in csv.DictReader(f))
    assert received == obs.sat.shape[0]


def test_bag_reads_back_with_anyreader(recording) -> None:  # type: ignore[no-untyped-def]
    import cv2
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    counts: dict[str, int] = {}
    stamps: dict[str, list[int]] = {}
    with AnyReader(
        [recording.out_dir / "sensors.bag"], default_typestore=get_typestore(Stores.ROS1_NOETIC)
    ) as reader:
        for conn, t_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            stamps.setdefault(conn.topic, []).append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            assert stamps[conn.topic][-1] == t_ns
            if conn.topic == "/camera/image_color/compressed":
                img = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR)
                assert img.shape == (128, 128, 3) and msg.format == "jpeg"
            elif conn.topic == "/velodyne_points":
                names = [f.name for f in msg.fields]
                assert names == ["x", "y", "z", "intensity", "ring"]
                pts = np.frombuffer(
                    bytes(msg.data),
                    dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("i", "<f4"), ("ring", "<u2")],
                )
                assert pts.shape[0] == msg.width > 100 and pts["ring"].max() <= 31
                assert np.all(np.hypot(pts["x"], pts["y"]) < 101.0)
            elif conn.topic == "/imu/data":
                q = msg.orientation
                assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, abs_tol=1e-9)
                assert 9.0 < msg.linear_acceleration.z < 10.6
    assert counts["/camera/image_color/compressed"] == 4
    assert counts["/velodyne_points"] == 4
    assert 300 <= counts["/imu/data"] <= 400
    # stamps are UTC unix time: GPST minus 18 leap seconds
    from skyfactor.gnss.rinex_obs import read_obs
    from skyfactor.gnss.time import gps_to_unix

    obs = read_obs(recording.out_dir / "obs.rnx")
    first = stamps["/camera/image_color/compressed"][0] / 1e9
    # the first frame is taken at the start; the first epoch is stamped up to 3 ms off it (u-blox stamps)
    assert first == pytest.approx(float(gps_to_unix(obs.week[0], obs.tow_s[0])[0]), abs=3.001e-3)
    assert first == pytest.approx(float(gps_to_unix(obs.week[0], round(float(obs.tow_s[0])))[0]), abs=1e-6)
    assert float(gps_to_unix(obs.week[0], obs.tow_s[0])[0]) == pytest.approx(
        (obs.week[0] * 604800 + obs.tow_s[0]) + 315964800 - 18, abs=1e-6
    )


def test_same_seed_same_bytes(tmp_path: Path, small_canyon_scene, recording) -> None:  # type: ignore[no-untyped-def]
    again = simulate(small_canyon_scene, tmp_path / "b", epochs=4, seed=3)
    for role, path in recording.files.items():
        assert path.read_bytes() == again.files[role].read_bytes() or role == "dataset", role
    other = simulate(small_canyon_scene, tmp_path / "c", epochs=4, seed=4, sensors=False)
    assert other.files["obs"].read_bytes() != recording.files["obs"].read_bytes()


def test_paper_camera_focal_length_scales_with_size() -> None:
    cam = camera_from_settings(CameraSettings(size_px=1024))
    assert isinstance(cam, PaperCamera)
    assert cam.f_px == pytest.approx(583.0 * 1024 / 2048)


@pytest.mark.parametrize("model", ["paper", "equidistant", "kannala-brandt", "omni"])
def test_projected_roof_edge_separates_sky_and_facade(make_wall_scene, model: str) -> None:  # type: ignore[no-untyped-def]
    scene = make_wall_scene(model=model)
    world = build_world(scene, StreetAxis(0.0, 0.0, 400.0, -10.0, 100.0), 50.0, np.random.default_rng(0))
    sun = sun_direction_enu(scene.start_utc, math.radians(scene.lat_deg), math.radians(scene.lon_deg))
    r = Renderer(world, scene.camera, sun, np.random.default_rng(1))
    p_cam = np.array([0.0, 0.0, 1.9])
    img = r.render(p_cam, 0.0, 0.0).astype(np.float64)
    edge_el = math.degrees(math.atan2(60.0 - 1.9, 10.0))
    for az in (70.0, 90.0, 110.0):
        el_e = math.degrees(math.atan((60.0 - 1.9) / (10.0 / math.sin(math.radians(az)))))
        assert el_e <= edge_el + 1e-9
        px, ok = sky_direction_to_pixel(
            r.camera, np.radians([el_e + 4.0, el_e - 4.0]), np.radians([az, az]), 0.0, r.mount
        )
        assert ok.all()
        sky, wall = (img[round(y), round(x)] for x, y in px)
        assert sky.mean() > wall.mean() + 30.0, (model, az, sky, wall)
        assert sky[2] > sky[0]  # blue sky


def test_lidar_sees_the_wall_at_its_distance(make_wall_scene) -> None:  # type: ignore[no-untyped-def]
    from skyfactor.experiments.simulation.lidar import scan
    from skyfactor.experiments.simulation.scene import LidarSettings

    scene = make_wall_scene()
    world = build_world(scene, StreetAxis(0.0, 0.0, 400.0, -10.0, 100.0), 50.0, np.random.default_rng(0))
    settings = LidarSettings(azimuth_resolution_deg=1.0, dropout=0.0, range_noise_m=0.0)
    sc = scan(world, settings, np.zeros(3), 0.0, 0.0, np.random.default_rng(0))
    right = (np.abs(sc.xyz_m[:, 1]) < 0.5) & (sc.xyz_m[:, 2] > 0.0)  # x right = east at heading 0
    assert np.allclose(sc.xyz_m[right, 0], 10.0, atol=0.01)
    ground = sc.ring == 0
    assert np.allclose(sc.xyz_m[ground, 2], -2.05, atol=0.01)


def test_simulator_streams_are_independent_of_sensors() -> None:
    a = Simulator(load_scene("canyon-regular"), 3, seed=9).run_gnss()
    b = Simulator(load_scene("canyon-regular"), 3, seed=9).run_gnss()
    assert np.array_equal(a.pr_m, b.pr_m, equal_nan=True)
