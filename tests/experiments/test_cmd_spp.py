"""``skyfactor spp`` on bad input: clear messages, and every input epoch in the CSV."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from skyfactor.experiments.cli import main

from ..conftest import real_data

HK = "hk_tst_20190428_ublox_kinematic"


def _hk_slice(tmp_path: Path, n_epochs: int) -> Path:
    src = real_data(HK, "COM3_190428_124409.obs").read_bytes().split(b"\n")
    out, seen = [], 0
    for line in src:
        if line.startswith(b">"):
            seen += 1
            if seen > n_epochs:
                break
        out.append(line)
    p = tmp_path / "slice.obs"
    p.write_bytes(b"\n".join(out) + b"\n")
    return p


def _navs() -> list[str]:
    return [str(real_data(HK, "hksc1180.19n")), str(real_data(HK, "hksc1180.19b"))]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_csv_lists_every_epoch_with_status(tmp_path: Path) -> None:
    obs = _hk_slice(tmp_path, 40)
    rc = main(
        ["spp", str(obs), *_navs(), "-o", str(tmp_path / "o.pos"), "--csv", str(tmp_path / "o.csv"), "-q"]
    )
    assert rc == 0
    rows = _rows(tmp_path / "o.csv")
    assert len(rows) == 40
    assert rows[0]["week"] == "2051" and float(rows[0]["tow"]) == pytest.approx(45873.997)
    assert {r["status"] for r in rows} == {"ok"}
    # Floats at full precision (repr), covariance of the ECEF position present.
    assert len(rows[0]["x_m"].split(".")[1]) > 4 and float(rows[0]["cov_xx"]) > 0.0


def test_garbled_and_truncated_obs_keep_every_epoch(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    obs = _hk_slice(tmp_path, 30)
    lines = obs.read_text().split("\n")
    epoch_lines = [i for i, line in enumerate(lines) if line.startswith(">")]
    lines[epoch_lines[5] + 2] = "G 6  2067249#.775   garbled!"  # a garbled record line
    bad = tmp_path / "bad.obs"
    bad.write_text("\n".join(lines[: epoch_lines[-1] + 3]))  # the last epoch cut short
    rc = main(["spp", str(bad), *_navs(), "-o", str(tmp_path / "o.pos"), "--csv", str(tmp_path / "o.csv")])
    assert rc == 0
    err = capsys.readouterr().err
    assert f"bad.obs:{epoch_lines[5] + 3}" in err  # the warning names the file and line
    rows = _rows(tmp_path / "o.csv")
    assert len(rows) == 30  # nothing silently dropped
    assert all(r["status"] for r in rows)


def test_too_few_satellites_is_a_status_not_a_crash(tmp_path: Path) -> None:
    obs = _hk_slice(tmp_path, 5)
    rc = main(["spp", str(obs), *_navs(), "-o", str(tmp_path / "o.pos"), "--csv", str(tmp_path / "o.csv"),
               "--systems", "C", "-q"])  # fmt: skip
    rows = _rows(tmp_path / "o.csv")
    assert rc == 1 and len(rows) == 5
    assert {r["status"] for r in rows} == {"too_few_sats"}
    assert rows[0]["reason"] == "2 satellites for 4 unknowns" and rows[0]["x_m"] == ""


def test_unusable_nav_and_unknown_version_give_clear_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    obs = _hk_slice(tmp_path, 3)
    empty_nav = tmp_path / "empty.19n"
    empty_nav.write_text(
        "     3.02           N: GNSS NAV DATA    G: GPS              RINEX VERSION / TYPE\n"
        "                                                            END OF HEADER\n"
    )
    rc = main(["spp", str(obs), str(empty_nav), "-o", str(tmp_path / "o.pos")])
    assert rc == 1
    assert "empty.19n" in capsys.readouterr().err
    v9 = tmp_path / "v9.obs"
    v9.write_text(
        obs.read_text().replace("     3.03           OBSERVATION", "     9.03           OBSERVATION", 1)
    )
    rc = main(["spp", str(v9), *_navs(), "-o", str(tmp_path / "o.pos")])
    assert rc == 1
    err = capsys.readouterr().err
    assert "v9.obs:1" in err and "9.03" in err
