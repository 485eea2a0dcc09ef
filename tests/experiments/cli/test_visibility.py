"""``skyfactor visibility``: every epoch x record in the CSV, reasons for broken sensor epochs, bad input."""

from __future__ import annotations

import csv
import re
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from skyfactor.experiments.cli import main
from skyfactor.experiments.datasets import load_dataset, read_signal_truth
from skyfactor.experiments.pipeline import perceive_dataset
from skyfactor.experiments.results.metrics import visibility_metrics
from skyfactor.experiments.results.visibility_csv import BASE_COLUMNS, LIDAR_COLUMNS
from skyfactor.experiments.spp import load_rinex

N_EPOCHS = 6
NO_IMAGE, CORRUPT_IMAGE, NO_HEADING = 1, 3, 4
"""Epochs whose image is dropped, whose image is made undecodable, whose AHRS messages are dropped."""


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _rewrite_bag(src: Path, dst: Path, edit: Callable[[str, int, Any], Any | None]) -> None:
    """Copy a ROS1 bag; ``edit(topic, log_time_ns, msg)`` returns the message to write or None to drop it."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    with AnyReader([src]) as reader, Writer(dst) as writer:
        conns: dict[int, Any] = {}  # added on the first message written: a topic left empty is not in the bag
        for c, t_ns, raw in reader.messages():
            msg = edit(c.topic, t_ns, reader.deserialize(raw, c.msgtype))
            if msg is None:
                continue
            if c.id not in conns:
                conns[c.id] = writer.add_connection(c.topic, c.msgtype, typestore=ts)
            writer.write(conns[c.id], t_ns, ts.serialize_ros1(msg, c.msgtype))


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 6-epoch canyon recording (128 px camera) with one image dropped, one corrupt, one heading gap."""
    from skyfactor.experiments.simulation import load_scene, simulate

    scene = load_scene("canyon-regular")
    scene = replace(
        scene,
        camera=replace(scene.camera, size_px=128),
        lidar=replace(scene.lidar, azimuth_resolution_deg=3.0),
    )
    out = tmp_path_factory.mktemp("vis_rec")
    simulate(scene, out, epochs=N_EPOCHS, seed=3)
    from rosbags.highlevel import AnyReader

    with AnyReader([out / "sensors.bag"]) as r:
        image_t = sorted(t for c, t, _ in r.messages() if c.topic == "/camera/image_color/compressed")
    assert len(image_t) == N_EPOCHS  # one image per 1 Hz epoch, stamped at the epoch

    def edit(topic: str, t_ns: int, msg: Any) -> Any | None:
        if topic == "/camera/image_color/compressed" and t_ns == image_t[NO_IMAGE]:
            return None
        if topic == "/camera/image_color/compressed" and t_ns == image_t[CORRUPT_IMAGE]:
            return replace(msg, data=np.frombuffer(b"\xff\xd8\xff\xe0 not a jpeg", np.uint8))
        if topic == "/imu/data" and abs(t_ns - image_t[NO_HEADING]) < 250_000_000:
            return None  # no orientation within the 0.1 s AHRS tolerance
        return msg

    src = out / "sensors_orig.bag"
    (out / "sensors.bag").rename(src)
    _rewrite_bag(src, out / "sensors.bag", edit)
    return out


@pytest.fixture(scope="module")
def default_run(recording: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path, str]:
    csv_path = tmp_path_factory.mktemp("vis_out") / "sub" / "vis.csv"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["visibility", str(recording / "dataset.toml"), "--out", str(csv_path), "-q"])
    return rc, csv_path, buf.getvalue()


def test_every_epoch_and_record_is_in_the_csv(recording: Path, default_run: tuple[int, Path, str]) -> None:
    rc, csv_path, _ = default_run
    assert rc == 0
    with csv_path.open() as fh:
        header = fh.readline().strip().split(",")
    assert header == [*BASE_COLUMNS, *LIDAR_COLUMNS]  # the bag has the scan topic: LiDAR on by default
    rows = _rows(csv_path)
    cfg = load_dataset(recording / "dataset.toml")
    _, _, table = load_rinex(cfg.obs, cfg.nav, cfg.systems)
    assert table.n_epochs == N_EPOCHS
    expected = [
        (repr(float(table.tow_s[e])), str(s)) for e, s in zip(table.epoch_index, table.sat, strict=True)
    ]
    assert [(r["tow"], r["sat"]) for r in rows] == expected  # every record of every epoch, in file order
    assert {r["week"] for r in rows} == {str(int(table.week[0]))}
    for r in rows:
        assert r["class"] in ("los", "nlos", "unknown")
        conf = float(r["confidence"])
        if r["class"] == "unknown":
            assert conf == 0.0 and r["reason"], r
        else:
            assert 0.5 <= conf <= 1.0 and r["reason"] == "", r
            assert 15.0 <= float(r["el_deg"]) <= 90.0 and 0.0 <= float(r["az_deg"]) < 360.0
            assert 0.0 <= float(r["pixel_x"]) < 128.0 and 0.0 <= float(r["pixel_y"]) < 128.0
        if r["class"] != "nlos":
            assert r["delay_m"] == "" and r["delay_sigma_m"] == ""
        elif r["delay_m"]:
            assert float(r["delay_m"]) > 0.0 and float(r["delay_sigma_m"]) > 0.0
    nlos = [r for r in rows if r["class"] == "nlos"]
    assert nlos and any(r["delay_m"] for r in nlos)  # NLOS rows received reflection delays from the LiDAR


def test_broken_sensor_epochs_are_unknown_with_a_reason(default_run: tuple[int, Path, str]) -> None:
    rows = _rows(default_run[1])
    tows = sorted({float(r["tow"]) for r in rows})
    by_epoch = {i: [r for r in rows if float(r["tow"]) == t] for i, t in enumerate(tows)}
    expected = {
        NO_IMAGE: r"no image at this epoch \(none within 0\.5 s\)",
        CORRUPT_IMAGE: r"image corrupt \(.+\)",
        NO_HEADING: r"heading missing \(no AHRS orientation within 0\.1 s\)",
    }
    for i, pattern in expected.items():
        assert by_epoch[i] and all(r["class"] == "unknown" for r in by_epoch[i]), i
        above = [r for r in by_epoch[i] if not r["reason"].startswith("below elevation mask")]
        assert above and all(re.fullmatch(pattern, r["reason"]) for r in above), (i, above[0]["reason"])
    for i in set(range(N_EPOCHS)) - set(expected):
        assert any(r["class"] != "unknown" for r in by_epoch[i]), i  # the good epochs were classified


def test_full_precision_and_summary_accuracy(recording: Path, default_run: tuple[int, Path, str]) -> None:
    _, csv_path, _ = default_run
    rows = _rows(csv_path)
    res = perceive_dataset(recording / "dataset.toml")
    p = res.perception
    assert [float(r["el_deg"]) for r in rows] == list(np.rad2deg(p.el_rad))  # repr round-trips exactly
    assert [float(r["confidence"]) for r in rows] == list(p.confidence)
    # the accuracy the summary prints is visibility_metrics over the CSV's decided rows and signals.csv
    cfg = load_dataset(recording / "dataset.toml")
    assert cfg.truth is not None and cfg.truth.signals is not None
    sig = read_signal_truth(cfg.truth.signals)
    truth = {(float(t), str(s)): str(c) for t, s, c in zip(sig.tow_s, sig.sat, sig.cls, strict=True)}
    pred = np.array([{"los": 0, "nlos": 1}.get(r["class"], -1) for r in rows])
    true = np.array([truth.get((float(r["tow"]), r["sat"]), "") for r in rows])
    vm = visibility_metrics(pred, true)
    assert vm["los_total"] + vm["nlos_total"] > 0
    assert res.metrics == vm


def test_summary_on_stdout(recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["visibility", str(recording / "dataset.toml"), "--out", str(tmp_path / "v.csv")])
    assert rc == 0
    out = capsys.readouterr().out
    n = len(_rows(tmp_path / "v.csv"))
    assert f"{N_EPOCHS} epochs, {n} records" in out and "LiDAR on" in out
    m = re.search(r"LOS (\d+), NLOS (\d+), foliage (\d+), unknown (\d+)", out)
    assert m is not None and sum(int(g) for g in m.groups()) == n
    assert "no image at this epoch" in out and "image corrupt" in out and "heading missing" in out
    assert re.search(r"accuracy vs signal truth .*: LOS \d+\.\d% of \d+, NLOS", out)


@pytest.mark.parametrize(
    ("options", "check"),
    [
        (["--no-lidar"], "no_lidar"),
        (["--method", "paper", "--lidar"], "lidar"),
        (["--systems", "C"], "bds"),
        (["--elev-mask-deg", "45"], "mask"),
    ],
)
def test_options(recording: Path, tmp_path: Path, options: list[str], check: str) -> None:
    out = tmp_path / "v.csv"
    assert main(["visibility", str(recording / "dataset.toml"), "--out", str(out), "-q", *options]) == 0
    with out.open() as fh:
        header = fh.readline().strip().split(",")
    rows = _rows(out)
    assert header == [*BASE_COLUMNS, *(() if check == "no_lidar" else LIDAR_COLUMNS)]
    if check == "bds":
        assert rows and all(r["sat"].startswith("C") for r in rows)
    if check == "mask":
        low = [r for r in rows if r["el_deg"] and float(r["el_deg"]) < 45.0]
        assert low and all(r["reason"] == "below elevation mask (45 deg)" for r in low)
        assert all(r["class"] == "unknown" for r in low)
    if check == "lidar":
        assert any(r["class"] == "nlos" for r in rows)


def test_no_position_fix_exits_1_with_every_row_explained(recording: Path, tmp_path: Path) -> None:
    """GPS alone (3 satellites in this canyon): no WLS fix, so no directions; the CSV still lists everything."""
    out = tmp_path / "v.csv"
    assert (
        main(["visibility", str(recording / "dataset.toml"), "--out", str(out), "-q", "--systems", "G"]) == 1
    )
    rows = _rows(out)
    assert len({r["tow"] for r in rows}) == N_EPOCHS and all(r["sat"].startswith("G") for r in rows)
    assert {(r["class"], r["reason"], r["el_deg"]) for r in rows} == {
        ("unknown", "no reference position (WLS solved no epoch)", "")
    }


def _toml_copy(src: Path, dst_dir: Path, drop_table: str = "", bag: str = "") -> Path:
    """A copy of the recording's dataset.toml in ``dst_dir`` (paths made absolute), without ``[drop_table]``
    (and its sub-tables), its bag renamed to ``bag``."""
    text = (src / "dataset.toml").read_text()
    for name in ("obs.rnx", "nav.rnx", "truth/trajectory.csv", "truth/signals.csv", "sensors.bag"):
        text = text.replace(f'"{name}"', f'"{src / name}"')
    if drop_table:
        text = re.sub(rf"^\[{re.escape(drop_table)}(?:\.\w+)?\]\n(?:(?!\[).*\n)*", "", text, flags=re.M)
        assert f"[{drop_table}]" not in text
    if bag:
        text = text.replace(f'"{src / "sensors.bag"}"', f'"{bag}"')
    dst = dst_dir / "dataset.toml"
    dst.write_text(text)
    return dst


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("missing", r"nope\.toml: no such file \(the dataset file\); check the path"),
        ("bad_toml", r"dataset\.toml:2: not valid TOML"),
        ("no_camera", r"dataset\.toml: no \[camera\] table: the visibility command needs the camera model"),
        ("no_sensors", r"dataset\.toml: no \[sensors\] table: .*add \[sensors\] bag ="),
        ("no_bag", r"dataset\.toml: \[sensors\] bag: file not found: .*gone\.bag"),
        ("corrupt_bag", r"sensors\.bag: cannot open the sensor bag \(.+\); check that it is a complete ROS1"),
        (
            "no_image_topic",
            r"sensors\.bag: no image topic /cam \(topics: /camera/image_color/compressed, "
            r"/imu/data, /velodyne_points\); set \[sensors\.topics\] image in dataset\.toml",
        ),
    ],
)
def test_bad_input_exits_1_with_a_clear_message(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, message: str
) -> None:
    toml = recording / "dataset.toml"
    extra: list[str] = []
    if case == "missing":
        toml = tmp_path / "nope.toml"
    elif case == "bad_toml":
        toml = tmp_path / "dataset.toml"
        toml.write_text('[dataset]\nobs = "obs.rnx\n')
    elif case in ("no_camera", "no_sensors"):
        toml = _toml_copy(recording, tmp_path, drop_table=case.removeprefix("no_"))
    elif case == "no_bag":
        toml = _toml_copy(recording, tmp_path, bag="gone.bag")
    elif case == "corrupt_bag":
        (tmp_path / "sensors.bag").write_bytes(b"#ROSBAG V2.0\n" + b"\x00garbage" * 50)
        toml = _toml_copy(recording, tmp_path, bag=str(tmp_path / "sensors.bag"))
    elif case == "no_image_topic":
        toml = _toml_copy(recording, tmp_path)
        toml.write_text(
            toml.read_text().replace('image = "/camera/image_color/compressed"', 'image = "/cam"')
        )
    out = tmp_path / "out.csv"
    rc = main(["visibility", str(toml), "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.startswith("skyfactor visibility: error: ")
    assert re.search(message, err), err
    assert not out.exists()


def test_help_documents_the_columns(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["visibility", "--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    for text in (
        "week,tow,sat,class,confidence,el_deg,az_deg,pixel_x,pixel_y,reason",
        "--no-lidar",
        "--method",
    ):
        assert text in out


def test_lidar_defaults_to_off_without_a_scan_topic(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "no_scans.bag"
    _rewrite_bag(
        recording / "sensors.bag", bag, lambda topic, _t, msg: None if topic == "/velodyne_points" else msg
    )
    toml = _toml_copy(recording, tmp_path, bag=str(bag))
    assert main(["visibility", str(toml), "--out", str(tmp_path / "a.csv")]) == 0
    assert "LiDAR off" in capsys.readouterr().out
    with (tmp_path / "a.csv").open() as fh:
        assert fh.readline().strip().split(",") == list(BASE_COLUMNS)
    # asked for explicitly: the columns are there, empty, and a warning says why
    assert main(["visibility", str(toml), "--out", str(tmp_path / "b.csv"), "--lidar"]) == 0
    err = capsys.readouterr().err
    assert "warning: LiDAR: no reflection delays: no LiDAR scan (/velodyne_points)" in err
    rows = _rows(tmp_path / "b.csv")
    assert rows and {(r["delay_m"], r["delay_sigma_m"]) for r in rows} == {("", "")}


def test_camera_level_reasons_come_from_the_classifier(recording: Path) -> None:
    """Undecided in-view records of a classified epoch carry the classifier's own reason, not one read off pixels."""
    from skyfactor.perception.classes import UnknownReason, Visibility

    res = perceive_dataset(recording / "dataset.toml", lidar=False)
    p, t = res.perception, res.table
    unknown = p.cls == Visibility.UNKNOWN
    assert np.all((p.reason == "") == ~unknown)  # a reason exactly where the class is undecided
    assert {UnknownReason(r) for r in p.reason} <= set(UnknownReason)
    classified = np.bincount(t.epoch_index[~unknown], minlength=t.n_epochs) > 0
    cam = unknown & p.in_view & classified[t.epoch_index]
    camera_reasons = {UnknownReason.OUTSIDE_IMAGE, UnknownReason.OUTSIDE_CIRCLE, UnknownReason.UNDECIDED}
    assert {UnknownReason(r) for r in p.reason[cam]} <= camera_reasons
    assert res.config.camera is not None
    model = res.config.camera.model
    out_img = p.reason == UnknownReason.OUTSIDE_IMAGE.value
    assert not np.any(
        np.all(np.isfinite(p.pixel_xy[out_img]), axis=1) & model.inside_image(p.pixel_xy[out_img])
    )
    circle = p.reason == UnknownReason.OUTSIDE_CIRCLE.value
    assert np.all(model.inside_image(p.pixel_xy[circle]))
    # the CSV text is the reason and its detail
    high = perceive_dataset(recording / "dataset.toml", lidar=False, elev_mask_deg=45.0)
    low = np.flatnonzero(high.perception.reason == UnknownReason.BELOW_MASK.value)
    assert low.size and set(high.reason[low]) == {"below elevation mask (45 deg)"}
    assert set(high.perception.reason_detail[low]) == {"45 deg"}
