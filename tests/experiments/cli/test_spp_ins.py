"""``skyfactor spp --estimator ins``: the GNSS/INS window on a RINEX file with the IMU of a ROS bag."""

from __future__ import annotations

from pathlib import Path

import pytest

from skyfactor.experiments.cli import main


def test_spp_ins_with_the_bag_imu(simulated_recording, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    d = simulated_recording.out_dir
    out = tmp_path / "o.pos"
    rc = main(["spp", str(d / "obs.rnx"), str(d / "nav.rnx"), "-o", str(out), "--systems", "G,C",
               "--estimator", "ins", "--imu", str(d / "sensors.bag"), "--lever-arm-m", "0,0,0.9",
               "--csv", str(tmp_path / "o.csv"), "-q"])  # fmt: skip
    rows = (tmp_path / "o.csv").read_text().splitlines()
    assert len(rows) == 1 + 4  # every epoch is a row
    assert "estimator : ins" in out.read_text()
    assert rc in (0, 1) and (rc == 0) == any(",ok," in r for r in rows[1:])


def test_spp_ins_needs_an_imu(
    simulated_recording, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    d = simulated_recording.out_dir
    args = [
        "spp",
        str(d / "obs.rnx"),
        str(d / "nav.rnx"),
        "-o",
        str(tmp_path / "o.pos"),
        "--estimator",
        "ins",
    ]
    assert main(args) != 0
    assert "--estimator ins needs the IMU: --imu BAG" in capsys.readouterr().err
    assert main([*args, "--imu", str(d / "sensors.bag"), "--imu-topic", "/nope"]) != 0
    err = capsys.readouterr().err
    assert "sensors.bag" in err and "no IMU topic /nope" in err
    assert not (tmp_path / "o.pos").exists()
