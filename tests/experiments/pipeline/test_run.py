"""``skyfactor run``: the HK 2019 acceptance against ``skyfactor spp``, and recordings with broken sensors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.experiments.cli import main
from skyfactor.experiments.datasets import load_dataset, read_truth
from skyfactor.experiments.pipeline import (
    RUN_METHODS,
    Estimator,
    PipelineSettings,
    parse_methods,
    run_dataset,
)
from skyfactor.experiments.results.folder import EPOCH_COLUMNS, write_result_folder
from skyfactor.experiments.results.metrics import enu_errors, positioning_metrics
from skyfactor.gnss.time import gps_to_unix

from ..bagtools import CORRUPT, short_obs, sky_jpeg, wall_points, write_bag, write_hk_toml


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_parse_methods() -> None:
    assert parse_methods("wls, fg-nc,wls") == (Estimator.WLS, Estimator.FG_NC)
    assert parse_methods("all") == RUN_METHODS
    with pytest.raises(ConfigError, match=r"unknown method 'wlsx'; choose from wls, wls-ne"):
        parse_methods("wls,wlsx")
    # an estimator kind the pipeline does not run (a kernel only GraphSettings offers) is refused too
    with pytest.raises(
        ConfigError, match=r"unknown method 'fg-cauchy'; choose from wls, .*, window, ins \(or 'all'\)"
    ):
        parse_methods("fg-cauchy")
    with pytest.raises(ConfigError, match=r"methods must be among wls, .*, window, ins, got fg-gm"):
        PipelineSettings(methods=(Estimator.WLS, Estimator.FG_GM))


def test_hk_run_matches_spp(tmp_path: Path, hk_dir: Path) -> None:
    """Acceptance: GNSS-only HK 2019, metrics over the 485 truth epochs, wls identical to ``skyfactor spp``."""
    toml = write_hk_toml(tmp_path)
    out = tmp_path / "run"
    assert (
        main(["run", str(toml), "--out", str(out), "--methods", "wls,wls-ne,fg-nc", "-q", "--no-plots"]) == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["dataset"] == "hk_tst_20190428" and m["epochs"] == 485
    assert set(m) == {"dataset", "epochs", "methods", "satellites", "timing_s"}  # no signal truth
    w = m["methods"]["wls"]
    assert w["epochs_solved"] == 485 and w["availability"] == 1.0
    # RTKLIB's single-point solution on the same input: RMS 24.0 m, p95 44.1 m (shared data README)
    assert w["rms_2d_m"] == pytest.approx(24.0, abs=0.1) and w["p95_2d_m"] == pytest.approx(44.1, abs=0.2)
    for name in ("wls-ne", "fg-nc"):
        assert m["methods"][name]["status"] == "not_applicable" and m["methods"][name]["epochs_solved"] == 0
        assert "no [sensors]" in m["methods"][name]["reason"]

    d = hk_dir
    csv_path = tmp_path / "spp.csv"
    rc = main(
        ["spp", str(d / "COM3_190428_124409.obs"), str(d / "hksc1180.19n"), str(d / "hksc1180.19b"),
         "-o", str(tmp_path / "spp.pos"), "--systems", "G,C", "--csv", str(csv_path), "-q"]
    )  # fmt: skip
    assert rc == 0
    spp = _rows(csv_path)
    cfg = load_dataset(toml)
    assert cfg.truth is not None
    truth = read_truth(cfg.truth)
    week = np.array([int(r["week"]) for r in spp])
    tow = np.array([float(r["tow"]) for r in spp])
    p = np.array([[float(r[k]) if r[k] else np.nan for k in ("x_m", "y_m", "z_m")] for r in spp])
    p_true, has = truth.at_epochs(week, tow)
    ref = positioning_metrics(enu_errors(p, p_true), has, np.array([r["status"] == "ok" for r in spp]))
    for key, value in ref.items():
        assert w[key] == pytest.approx(value, rel=1e-12, abs=1e-9), key

    rows = _rows(out / "epochs.csv")
    assert list(rows[0]) == EPOCH_COLUMNS
    assert len(rows) == 3 * len(spp)  # one row per epoch and method
    na = [r for r in rows if r["method"] == "wls-ne"]
    assert {r["status"] for r in na} == {"not_applicable"} and na[0]["x_m"] == ""
    wls_rows = [r for r in rows if r["method"] == "wls"]
    assert [r["x_m"] for r in wls_rows] == [r["x_m"] for r in spp]  # both written with repr: identical


@pytest.fixture()
def short_hk(tmp_path: Path, hk_dir: Path) -> tuple[Path, np.ndarray]:
    """The first 6 truth epochs of HK 2019 as their own recording; returns the obs and the epochs' TOW."""
    obs = short_obs(hk_dir / "COM3_190428_124409.obs", tmp_path / "short.obs", 46701.0, 6)
    tow = 46701.003 + np.arange(6)  # this stretch is stamped x.003 s
    return obs, tow


_CAMERA = """[camera]
model = "paper"
width = 128
height = 128
f_px = 32.0
[extrinsics]
gnss_antenna_m = [0.0, 0.0, 1.9]
lidar_m = [0.0, 0.0, 2.0]
"""


def test_broken_images_and_scans_still_give_a_full_result(
    tmp_path: Path, short_hk: tuple[Path, np.ndarray]
) -> None:
    obs, tow = short_hk
    unix = gps_to_unix(2051, np.round(tow))
    jpg, pts = sky_jpeg(), wall_points()
    write_bag(
        tmp_path / "sensors.bag",
        images=[
            (unix[0], jpg),
            (unix[1], CORRUPT),
            (unix[3], jpg),
            (unix[4], jpg),
            (unix[5], jpg),
        ],  # 2 missing
        scans=[
            (unix[0], pts),
            (unix[1], pts),
            (unix[2], pts),
            (unix[3], CORRUPT),
            (unix[5], pts),
        ],  # 4 missing
        imu=[(float(u), 1.0) for u in unix],
    )
    toml = write_hk_toml(tmp_path, obs, '[sensors]\nbag = "sensors.bag"\n' + _CAMERA)
    settings = PipelineSettings(methods=parse_methods("wls,wls-ne,wls-nc,fg-nc"), progress=False)
    run = run_dataset(load_dataset(toml), settings)
    assert run.table.n_epochs == 6
    files = write_result_folder(run, tmp_path / "out")
    assert {"metrics", "config", "epochs", "table", "error_plot", "skyplot"} <= set(files)
    assert any(k.startswith("sky_image") for k in files) and all(p.is_file() for p in files.values())
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["epochs"] == 6
    for name in ("wls", "wls-ne", "wls-nc", "fg-nc"):
        assert "status" not in m["methods"][name], name  # all applicable
        assert m["methods"][name]["epochs_solved"] >= 5
    p = run.perception
    assert p.image_status == ("ok", "corrupt", "missing", "ok", "ok", "ok")
    assert p.scan_status == ("ok", "ok", "ok", "corrupt", "missing", "ok")
    assert "image=corrupt" in p.epoch_note[1] and "image=missing" in p.epoch_note[2]
    assert "scan=corrupt" in p.epoch_note[3] and "scan=missing" in p.epoch_note[4] and p.epoch_note[0] == ""
    ep = run.table.epoch_index
    # the camera classified the epochs with an image (the lower half of the sky is a wall: some NLOS) ...
    for i in (0, 3, 4, 5):
        assert np.all(p.cls[(ep == i) & p.in_view] != 2) and np.any(p.cls[(ep == i) & p.in_view] == 1)
    # ... and left the others unknown, processed as plain measurements
    for i in (1, 2):
        assert np.all(p.cls[ep == i] == 2)
    # the wall at 7 m gave reflection delays on epochs with a scan, none where the scan is missing or corrupt
    corrected = np.isfinite(p.reflection_delay_m)
    assert np.any(corrected & (ep == 0)) and not np.any(corrected & np.isin(ep, [3, 4]))
    # an epoch without an image is solved as plain WLS (the start, the previous solution, differs slightly)
    np.testing.assert_allclose(
        run.results["wls-ne"].solution.p_ecef_m[1], run.results["wls"].solution.p_ecef_m[1], atol=1e-6
    )
    rows = _rows(tmp_path / "out" / "epochs.csv")
    assert len(rows) == 4 * 6
    marks = {(r["method"], round(float(r["tow"])) - 46701): (r["image"], r["scan"]) for r in rows}
    assert marks[("wls-nc", 1)] == ("corrupt", "ok") and marks[("wls", 2)] == ("missing", "ok")
    assert marks[("fg-nc", 3)] == ("ok", "corrupt") and marks[("wls", 4)] == ("ok", "missing")
    assert marks[("wls-ne", 0)] == ("ok", "ok")
    table = (tmp_path / "out" / "table.md").read_text()
    assert "## Positioning performance" in table and "classes from: camera" in table


@pytest.mark.parametrize("bag_bytes", [None, b"#ROSBAG V2.0\n" + b"\x00garbage" * 50])
def test_missing_or_corrupt_bag_gives_a_full_result(
    tmp_path: Path, short_hk: tuple[Path, np.ndarray], bag_bytes: bytes | None
) -> None:
    obs, _ = short_hk
    if bag_bytes is not None:
        (tmp_path / "sensors.bag").write_bytes(bag_bytes)
    toml = write_hk_toml(tmp_path, obs, '[sensors]\nbag = "sensors.bag"\n' + _CAMERA)
    run = run_dataset(
        load_dataset(toml), PipelineSettings(methods=parse_methods("wls,wls-ne"), progress=False)
    )
    assert run.results["wls"].solution.ok.all()
    ne = run.results["wls-ne"]
    assert not ne.applicable and set(ne.solution.status) == {"not_applicable"}
    assert ("bag not found" if bag_bytes is None else "cannot open the bag") in ne.reason
    assert set(run.perception.image_status) == {"no_bag"}
    write_result_folder(run, tmp_path / "out", plots=False)
    rows = _rows(tmp_path / "out" / "epochs.csv")
    assert len(rows) == 12 and {r["image"] for r in rows} == {"no_bag"}


def test_closed_choices_are_enums() -> None:
    from skyfactor.estimation.graph import RobustKernel
    from skyfactor.estimation.nlos import UncorrectedNlos
    from skyfactor.perception.classes import VisibilityMethod

    default = PipelineSettings()
    assert default.fg_nc_kernel is RobustKernel.HUBER
    assert default.nc_uncorrected is UncorrectedNlos.EXCLUDE_IF_REDUNDANT
    assert default.visibility_method is VisibilityMethod.DEFAULT
    # their values are accepted and converted (the command line and config.json give text)
    given = PipelineSettings(
        fg_nc_kernel="cauchy",  # type: ignore[arg-type]  # text is converted at run time
        nc_uncorrected="keep",  # type: ignore[arg-type]
        visibility_method="paper",  # type: ignore[arg-type]
        methods=("wls", "fg"),  # type: ignore[arg-type]
    )
    assert given.fg_nc_kernel is RobustKernel.CAUCHY and given.nc_uncorrected is UncorrectedNlos.KEEP
    assert given.visibility_method is VisibilityMethod.PAPER and given.methods == (
        Estimator.WLS,
        Estimator.FG,
    )
    doc = given.to_dict()
    assert (doc["fg_nc_kernel"], doc["nc_uncorrected"], doc["visibility_method"]) == (
        "cauchy",
        "keep",
        "paper",
    )
    assert doc["methods"] == ["wls", "fg"]
    with pytest.raises(ConfigError, match="fg_nc_kernel must be one of none, huber"):
        PipelineSettings(fg_nc_kernel="tukey")  # type: ignore[arg-type]
    with pytest.raises(
        ConfigError, match="nc_uncorrected must be one of keep, exclude, exclude-if-redundant, got 'drop'"
    ):
        PipelineSettings(nc_uncorrected="drop")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="visibility_method must be one of default, paper, got 'deep'"):
        PipelineSettings(visibility_method="deep")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="methods must be one of wls, wls-ne"):
        PipelineSettings(methods=("wls", "kalman"))  # type: ignore[arg-type]
