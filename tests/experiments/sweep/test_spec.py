"""The sweep file: parsed, checked against the real settings and methods, errors before any cell runs."""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path

import pytest

from skyfactor.errors import ConfigError, InputFileError
from skyfactor.experiments.cli import main
from skyfactor.experiments.sweep import build_settings, load_sweep, make_engine, setting_names
from skyfactor.experiments.sweep.spec import SettingsPoint

GOOD = """
[sweep]
methods = ["wls", "fg"]

[[recordings]]
scene = "canyon-regular"
seeds = [1, 2]
epochs = 5
sensors = false

[settings]
uncorrected_nlos_sigma_m = [10.0, 30.0]
"wls.elev_mask_deg" = [10, 15]
fg_nc_kernel = ["huber"]
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "sweep.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_a_good_file_gives_the_product_of_recordings_methods_and_grids(tmp_path: Path) -> None:
    spec = load_sweep(_write(tmp_path, GOOD))
    assert [r.label for r in spec.recordings] == ["canyon-regular-s1", "canyon-regular-s2"]
    assert [m.value for m in spec.methods] == ["wls", "fg"] and spec.baseline.value == "wls"
    assert len(spec.points) == 2 * 2 * 1 and spec.n_cells == 2 * 2 * 4
    assert spec.points[1].label == "uncorrected_nlos_sigma_m=10.0,wls.elev_mask_deg=15,fg_nc_kernel=huber"
    s = build_settings(spec.points[1], spec.methods, ("G", "C"))
    assert s.uncorrected_nlos_sigma_m == 10.0 and s.fg_nc_kernel.value == "huber"
    assert s.wls is not None and s.wls.systems == ("G", "C")
    assert s.wls.elev_mask_rad == pytest.approx(math.radians(15.0))


def test_nested_window_and_weighting_settings_are_real_fields() -> None:
    point = SettingsPoint(
        (("window.lag_s", 5.0), ("wls.weighting", "cn0-elevation"), ("nlos_noise.sigma_correction_m", 2.0))
    )
    s = build_settings(point, (), ("G",))
    assert s.window is not None and s.window.lag_s == 5.0 and s.window.wls.systems == ("G",)
    assert s.wls is not None and s.wls.weighting.name == "cn0-elevation"
    assert s.nlos_noise.sigma_correction_m == 2.0
    names = setting_names()
    assert {"window.lag_s", "wls.elev_mask_deg", "wls.elev_mask_rad", "fg_nc_kernel"} <= set(names)
    assert "methods" not in names and "progress" not in names


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            ("uncorrected_nlos_sigma_m = [10.0, 30.0]", "uncorrected_nlos_sigmaa_m = [10.0]"),
            r"sweep.toml:12: \[settings\] uncorrected_nlos_sigmaa_m: unknown setting; "
            "did you mean uncorrected_nlos_sigma_m",
        ),
        (
            ('methods = ["wls", "fg"]', 'methods = ["wls", "fgg"]'),
            r"sweep.toml:3: \[sweep\] methods: unknown method 'fgg'",
        ),
        (
            ("uncorrected_nlos_sigma_m = [10.0, 30.0]", "uncorrected_nlos_sigma_m = []"),
            r"sweep.toml:12: \[settings\] uncorrected_nlos_sigma_m: empty grid",
        ),
        (
            ('scene = "canyon-regular"', 'scene = "canyon-nowhere"'),
            r"sweep.toml:6: \[\[recordings\]\] scene: no built-in scene 'canyon-nowhere'",
        ),
        (('scene = "canyon-regular"', 'scene = "missing/scene.toml"'), r"scene.toml: no such file"),
        (
            ('fg_nc_kernel = ["huber"]', 'fg_nc_kernel = ["hubr"]'),
            r"sweep.toml:14: \[settings\] fg_nc_kernel: must be one of",
        ),
        (
            ("uncorrected_nlos_sigma_m = [10.0, 30.0]", "uncorrected_nlos_sigma_m = [-1.0]"),
            r"sweep.toml:12: \[settings\] uncorrected_nlos_sigma_m: uncorrected_nlos_sigma_m must be >= 0 m",
        ),
        (
            ("uncorrected_nlos_sigma_m = [10.0, 30.0]", 'uncorrected_nlos_sigma_m = ["ten"]'),
            r"must be a number",
        ),
        (
            ('methods = ["wls", "fg"]', 'methods = ["fg"]'),
            r"\[sweep\] baseline: 'wls' is not among the methods",
        ),
        (("seeds = [1, 2]", "seeds = []"), r"\[\[recordings\]\] seeds: empty list"),
        (("epochs = 5", "epochs = 0"), r"epochs: expected integers in \[1, 86400\]"),
        (("sensors = false", "sensor = false"), r"\[\[recordings\]\] sensor: unknown key"),
    ],
)
def test_bad_input_is_one_line_naming_file_line_and_key(
    tmp_path: Path, edit: tuple[str, str], match: str
) -> None:
    assert edit[0] in GOOD
    with pytest.raises(InputFileError, match=match):
        load_sweep(_write(tmp_path, GOOD.replace(edit[0], edit[1])))


def test_a_dataset_that_does_not_exist_is_refused(tmp_path: Path) -> None:
    text = '[sweep]\nmethods = ["wls"]\n\n[[recordings]]\ndataset = "nowhere/dataset.toml"\n'
    with pytest.raises(
        InputFileError,
        match=r"sweep.toml:5: \[\[recordings\]\] dataset: .*nowhere/dataset.toml: no such file",
    ):
        load_sweep(_write(tmp_path, text))


def test_the_cli_reports_bad_input_in_one_line_and_runs_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = _write(tmp_path, GOOD.replace('"wls.elev_mask_deg" = [10, 15]', '"wls.elev_mask_dg" = [10]'))
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "wls.elev_mask_dg: unknown setting; did you mean wls.elev_mask_deg" in err[0]
    assert "Traceback" not in err[0] and not out.exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_scheduler_that_does_not_answer_is_an_error_within_10_s(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("distributed", reason="Dask distributed not installed (pip install -e '.[cluster]')")
    address = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    with pytest.raises(
        ConfigError, match=r"--scheduler tcp://127.0.0.1:\d+: no Dask scheduler answered within"
    ):
        make_engine(1, scheduler=address)
    assert time.perf_counter() - t0 < 10.0
    sweep = _write(tmp_path, GOOD)
    t0 = time.perf_counter()
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--scheduler", address]) == 1
    assert time.perf_counter() - t0 < 12.0
    err = capsys.readouterr().err
    assert "no Dask scheduler answered" in err and "Traceback" not in err
    assert not (tmp_path / "out" / "cells").exists()


def test_engine_options_are_checked() -> None:
    with pytest.raises(ConfigError, match="expected an address such as tcp://host:8786"):
        make_engine(1, scheduler="localhost")
    with pytest.raises(ConfigError, match="only 'local' is known"):
        make_engine(1, cluster="slurm")


def test_the_example_sweep_is_valid(repo_root: Path) -> None:
    spec = load_sweep(repo_root / "examples" / "sweep_canyons.toml")
    assert {r.label for r in spec.recordings} == {
        "canyon-regular-s2020", "canyon-regular-s2022", "canyon-irregular-s2021", "canyon-irregular-s2023"
    }  # fmt: skip
    assert spec.n_cells == 4 * 5 * 2 and spec.baseline.value == "wls"
    assert all(r.sensors for r in spec.recordings)  # the camera and LiDAR methods need the sensor bag
