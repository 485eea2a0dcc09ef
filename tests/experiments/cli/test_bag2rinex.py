"""``skyfactor bag2rinex BAG --out OBS.rnx [--topic T]``: RINEX 3.04 that reads back as the bag's records field by
field, the exit codes and the one-line errors of the CLI contract."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from skyfactor.experiments.cli import main
from skyfactor.experiments.datasets.bag_gnss import read_rawx, write_rawx_bag
from skyfactor.gnss.rinex_obs import read_obs

from ..rawx_tools import SLOTS, assert_same_records, small_obs


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    return write_rawx_bag(tmp_path / "drive.bag", small_obs(), topic="/ublox_gps/rxmraw")


@pytest.mark.parametrize("name", ["obs.rnx", "obs.rnx.gz"])
def test_bag2rinex_output_reads_back_as_the_bags_records(
    bag: Path, tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sub" / name
    assert main(["bag2rinex", str(bag), "--out", str(out), "--topic", "/ublox_gps/rxmraw"]) == 0
    err = capsys.readouterr().err
    assert "skyfactor bag2rinex: 4/4 messages -> epochs, 35 satellite records" in err and str(out) in err
    written = read_obs(out)
    direct = read_rawx(bag, "/ublox_gps/rxmraw").data
    assert written.header.version == 3.04 and written.warnings == ()
    assert written.header.glonass_slots == SLOTS and written.header.leap_seconds == 18
    assert written.header.obs_types == direct.header.obs_types
    assert_same_records(written, direct)
    assert_same_records(written, small_obs())
    for code in direct.lli:
        np.testing.assert_array_equal(written.lli[code], direct.lli[code], err_msg=code)


def test_systems_option_keeps_only_those(bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "gc.rnx"
    assert (
        main(
            ["bag2rinex", str(bag), "-o", str(out), "--topic", "/ublox_gps/rxmraw", "--systems", "G,C", "-q"]
        )
        == 0
    )
    assert sorted(read_obs(out).header.obs_types) == ["C", "G"]


def test_bad_input_is_one_line_and_exit_1(
    bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o.rnx"
    assert main(["bag2rinex", str(tmp_path / "none.bag"), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    where = "(the bag: a ROS1 .bag file or a ROS2 bag folder)"
    gone = tmp_path / "none.bag"
    assert err == [f"skyfactor bag2rinex: error: {gone}: no such file or folder {where}; check the path"]
    assert main(["bag2rinex", str(bag), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].endswith("no topic /ublox/rxmraw; RxmRAWX topics in the bag: /ublox_gps/rxmraw; give one as "
                           "[gnss] topic / --topic")  # fmt: skip
    assert not out.exists()


def test_the_bag_is_never_overwritten(bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = bag.read_bytes()
    assert main(["bag2rinex", str(bag), "--out", str(bag), "--topic", "/ublox_gps/rxmraw"]) == 1
    assert f"--out would overwrite the input file {bag}" in capsys.readouterr().err
    assert bag.read_bytes() == before


def test_missing_out_is_a_usage_error(bag: Path) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["bag2rinex", str(bag)])
    assert exc.value.code == 2
