"""``[gnss] source = "bag"`` in ``dataset.toml``: the keys and their errors, and a simulated drive written both
ways (RINEX and RxmRAWX messages) giving identical ``skyfactor run`` results for every method."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from skyfactor.errors import InputFileError
from skyfactor.experiments.datasets import GnssConfig, GnssSource, load_dataset
from skyfactor.experiments.datasets.ublox_msgs import DEFAULT_RAWX_TOPIC

if TYPE_CHECKING:
    from skyfactor.experiments.simulation.simulate import SimulationResult


def _toml(tmp_path: Path, body: str) -> Path:
    (tmp_path / "a.nav").write_text("x")
    (tmp_path / "raw.bag").write_bytes(b"x")
    p = tmp_path / "dataset.toml"
    p.write_text(body)
    return p


def test_gnss_bag_source_with_its_own_bag_and_topic(tmp_path: Path) -> None:
    p = _toml(
        tmp_path,
        '[dataset]\nnav = "a.nav"\n[gnss]\nsource = "bag"\nbag = "raw.bag"\ntopic = "/ublox_gps/rxmraw"\n',
    )
    cfg = load_dataset(p)
    assert cfg.gnss == GnssConfig(GnssSource.BAG, (tmp_path / "raw.bag").resolve(), "/ublox_gps/rxmraw")
    assert cfg.obs == (tmp_path / "raw.bag").resolve()
    assert cfg.to_dict()["gnss"]["topic"] == "/ublox_gps/rxmraw"


def test_gnss_bag_defaults_to_the_sensor_bag_and_the_drivers_topic(tmp_path: Path) -> None:
    p = _toml(tmp_path, '[dataset]\nnav = "a.nav"\n[gnss]\nsource = "bag"\n[sensors]\nbag = "raw.bag"\n')
    cfg = load_dataset(p)
    assert cfg.gnss.bag == (tmp_path / "raw.bag").resolve() and cfg.gnss.topic == DEFAULT_RAWX_TOPIC
    assert cfg.sensors is not None and cfg.sensors.bag == cfg.gnss.bag


def test_without_gnss_table_the_source_is_rinex(tmp_path: Path) -> None:
    (tmp_path / "a.obs").write_text("x")
    p = _toml(tmp_path, '[dataset]\nobs = "a.obs"\nnav = "a.nav"\n')
    cfg = load_dataset(p)
    assert cfg.gnss.source is GnssSource.RINEX and cfg.obs.name == "a.obs" and "gnss" not in cfg.to_dict()


@pytest.mark.parametrize(
    ("body", "match"),
    [
        (
            '[gnss]\nsource = "ubx"\n',
            r"dataset\.toml:5: \[gnss\] source: must be one of 'rinex', 'bag', got 'ubx'",
        ),
        ('[gnss]\nsource = "bag"\n', r"dataset\.toml:5: \[gnss\] source: \"bag\" needs \[gnss\] bag"),
        (
            '[gnss]\nsource = "bag"\nbag = "none.bag"\n',
            r"dataset\.toml:6: \[gnss\] bag: file not found: .*none\.bag",
        ),
        (
            '[gnss]\nsource = "bag"\nbag = "raw.bag"\ntopic = "rxmraw"\n',
            r":7: \[gnss\] topic: must be an absolute",
        ),
        ('[gnss]\ntopic = "/ublox/rxmraw"\n', r":5: \[gnss\] topic: is only used with source = \"bag\""),
        ('[gnss]\nsource = "bag"\nbag = "raw.bag"\nport = 1\n', r"\[gnss\].*port"),
    ],
    ids=["unknown-source", "no-bag", "missing-bag", "relative-topic", "topic-without-bag", "unknown-key"],
)
def test_gnss_table_errors_name_file_line_and_key(tmp_path: Path, body: str, match: str) -> None:
    p = _toml(tmp_path, '[dataset]\nnav = "a.nav"\n\n' + body)
    with pytest.raises(InputFileError, match=match):
        load_dataset(p)


def test_obs_and_a_bag_source_together_are_refused(tmp_path: Path) -> None:
    (tmp_path / "a.obs").write_text("x")
    p = _toml(tmp_path, '[dataset]\nobs = "a.obs"\nnav = "a.nav"\n[gnss]\nsource = "bag"\nbag = "raw.bag"\n')
    with pytest.raises(
        InputFileError, match=r"dataset\.toml:2: \[dataset\] obs: is given with \[gnss\] source"
    ):
        load_dataset(p)


@pytest.fixture(scope="module")
def rawx_recording(tmp_path_factory: pytest.TempPathFactory) -> SimulationResult:
    """A 4-epoch canyon drive (64 px camera, coarse LiDAR, seed 3) whose sensor bag also carries the GNSS
    observations as RxmRAWX (the scene option ``[gnss] bag_rawx``)."""
    from skyfactor.experiments.simulation import load_scene, simulate

    scene = load_scene("canyon-irregular")
    scene = dataclasses.replace(
        scene,
        camera=dataclasses.replace(scene.camera, size_px=64),
        lidar=dataclasses.replace(scene.lidar, azimuth_resolution_deg=6.0),
        gnss=dataclasses.replace(scene.gnss, bag_rawx=True),
    )
    return simulate(scene, tmp_path_factory.mktemp("sim_rawx"), epochs=4, seed=3)


def test_the_simulators_bag_carries_the_rinex_records(rawx_recording: SimulationResult) -> None:
    from skyfactor.experiments.datasets.bag_gnss import read_rawx
    from skyfactor.gnss.rinex_obs import read_obs

    got = read_rawx(rawx_recording.files["bag"])
    rinex = read_obs(rawx_recording.files["obs"])
    assert got.data.warnings == () and got.n_messages == rinex.n_epochs == 4
    np.testing.assert_array_equal(got.data.tow_s, rinex.tow_s)
    assert got.data.sat.tolist() == rinex.sat.tolist()
    for code, values in rinex.obs.items():
        np.testing.assert_array_equal(got.data.obs[code], values, err_msg=code)


def test_a_simulated_drive_read_from_rinex_and_from_the_bag_gives_identical_results(
    rawx_recording: SimulationResult,
) -> None:
    """The simulator's ``dataset.toml`` (RINEX) and ``dataset_rawx.toml`` (the RxmRAWX messages of its sensor
    bag) run through ``run_dataset`` with every method: the same solution on every epoch, bit for bit."""
    from skyfactor.experiments.pipeline import PipelineSettings, parse_methods, run_dataset

    cfg = load_dataset(rawx_recording.files["dataset"])
    from_bag = load_dataset(rawx_recording.files["dataset"].with_name("dataset_rawx.toml"))
    assert from_bag.gnss == GnssConfig(GnssSource.BAG, rawx_recording.files["bag"], DEFAULT_RAWX_TOPIC)
    assert from_bag.obs == rawx_recording.files["bag"] and cfg.gnss.source is GnssSource.RINEX
    settings = PipelineSettings(methods=parse_methods("all"), progress=False)
    a, b = run_dataset(cfg, settings), run_dataset(from_bag, settings)
    np.testing.assert_array_equal(a.table.tow_s, b.table.tow_s)
    np.testing.assert_array_equal(a.table.pr_m, b.table.pr_m)
    np.testing.assert_array_equal(a.table.dop_hz, b.table.dop_hz)
    np.testing.assert_array_equal(a.table.cn0_dbhz, b.table.cn0_dbhz)
    assert list(a.results) == list(b.results) and len(a.results) == len(settings.methods)
    for name, ra in a.results.items():
        rb = b.results[name]
        assert ra.applicable == rb.applicable, name
        np.testing.assert_array_equal(ra.solution.status, rb.solution.status, err_msg=name)
        np.testing.assert_array_equal(ra.solution.p_ecef_m, rb.solution.p_ecef_m, err_msg=name)
    assert np.isfinite(a.results["wls"].solution.p_ecef_m).all()
