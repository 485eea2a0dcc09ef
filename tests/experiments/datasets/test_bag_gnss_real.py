"""The shared Hong Kong 2019 u-blox recording converted to a bag of RxmRAWX messages (the test helper
:func:`hk_rawx_bag`) and read back: the same records as the RINEX file, and the same WLS solution on every
epoch; ``skyfactor bag2rinex`` of that bag gives the same records and solutions again (skips without the data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from skyfactor.experiments.datasets.bag_gnss import RawxRead, read_rawx, write_rawx_bag
from skyfactor.gnss.obsdata import ObsData

HK = "hk_tst_20190428_ublox_kinematic"
HK_OBS = "COM3_190428_124409.obs"
HK_NAV = ("hksc1180.19n", "hksc1180.19b")


def hk_rawx_bag(obs_path: Path, out: Path, *, ros2: bool = False) -> Path:
    """The test helper: a RINEX observation file (the HK 2019 u-blox one) as a bag of ``ublox_msgs/RxmRAWX``
    messages on the driver's topic, one per epoch."""
    from skyfactor.gnss.rinex_obs import read_obs

    return write_rawx_bag(out, read_obs(obs_path), ros2=ros2)


@pytest.fixture(scope="module")
def hk_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, tuple[Path, ...], Path]:
    """(RINEX obs, nav files, the RxmRAWX bag made from the obs) of the HK recording; skips without it."""
    from tests.real_data import real_data

    obs = real_data(HK, HK_OBS)
    nav = tuple(real_data(HK, n) for n in HK_NAV)
    return obs, nav, hk_rawx_bag(obs, tmp_path_factory.mktemp("hk_bag") / "hk_rawx.bag")


@pytest.fixture(scope="module")
def hk_from_bag(hk_files: tuple[Path, tuple[Path, ...], Path]) -> tuple[RawxRead, np.ndarray, np.ndarray]:
    """The bag read back, and its WLS status and positions."""
    _obs, nav, bag = hk_files
    got = read_rawx(bag)
    return (got, *_wls(got.data, nav))


def _assert_same(got: ObsData, want: ObsData) -> None:
    np.testing.assert_array_equal(got.week, want.week)
    np.testing.assert_array_equal(got.tow_s, want.tow_s)
    np.testing.assert_array_equal(got.epoch_index, want.epoch_index)
    assert got.sat.tolist() == want.sat.tolist()
    for code, values in want.obs.items():
        np.testing.assert_array_equal(got.obs[code], values, err_msg=code)
        if code[0] == "L":  # RTKLIB writes LLI beside blank phases too; a bag has no phase there
            has = np.isfinite(values)
            np.testing.assert_array_equal(got.lli[code][has], want.lli[code][has], err_msg=code)


def _wls(obs: ObsData, nav_paths: tuple[Path, ...]) -> tuple[np.ndarray, np.ndarray]:
    from skyfactor.estimation.wls import WlsSettings, solve_wls
    from skyfactor.gnss.epoch import build_measurements
    from skyfactor.gnss.rinex_nav import read_nav

    nav = read_nav(list(nav_paths))
    ws = WlsSettings(systems=("G", "C"))
    sol = solve_wls(build_measurements(obs, nav, systems=ws.systems), nav.iono_gps, ws, iono_bds=nav.iono_bds)
    return sol.status, sol.p_ecef_m


def test_hk_bag_reads_back_the_rinex_records(
    hk_files: tuple[Path, tuple[Path, ...], Path], hk_from_bag: tuple[RawxRead, np.ndarray, np.ndarray]
) -> None:
    from skyfactor.gnss.rinex_obs import read_obs

    rinex = read_obs(hk_files[0])
    got = hk_from_bag[0]
    assert got.n_messages == rinex.n_epochs == 1760
    _assert_same(got.data, rinex)
    assert got.dropped == () and got.data.unreadable == ()
    frac = np.round(np.mod(got.data.tow_s, 1.0), 3)
    assert {0.997, 0.001, 0.003, 0.993}.issubset(set(frac.tolist()))  # the receiver's ms clock steps


def test_hk_bag_solves_within_1_mm_of_the_rinex_run_on_every_epoch(
    hk_files: tuple[Path, tuple[Path, ...], Path], hk_from_bag: tuple[RawxRead, np.ndarray, np.ndarray]
) -> None:
    from skyfactor.gnss.rinex_obs import read_obs

    obs_path, nav, _bag = hk_files
    st_r, p_r = _wls(read_obs(obs_path), nav)
    _got, st_b, p_b = hk_from_bag
    np.testing.assert_array_equal(st_b, st_r)
    solved = np.isfinite(p_r).all(axis=1)
    assert solved.sum() > 1700
    assert np.max(np.linalg.norm(p_b[solved] - p_r[solved], axis=1)) <= 1e-3


def test_bag2rinex_of_the_hk_bag_reads_and_solves_the_same(
    hk_files: tuple[Path, tuple[Path, ...], Path],
    hk_from_bag: tuple[RawxRead, np.ndarray, np.ndarray],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from skyfactor.experiments.cli import main
    from skyfactor.gnss.rinex_obs import read_obs

    _obs, nav, bag = hk_files
    out = tmp_path / "hk_from_bag.rnx"
    assert main(["bag2rinex", str(bag), "--out", str(out)]) == 0
    assert (
        "1760/1760 messages -> epochs, 26146 satellite records (C 14335, G 11811)" in capsys.readouterr().err
    )
    got, st_d, p_d = hk_from_bag
    direct = got.data
    written = read_obs(out)
    assert written.warnings == () and written.header.version == 3.04
    _assert_same(written, direct)
    np.testing.assert_array_equal(written.lli["L1C"], direct.lli["L1C"])
    st_w, p_w = _wls(written, nav)
    np.testing.assert_array_equal(st_w, st_d)
    np.testing.assert_array_equal(p_w, p_d)
