"""Acceptance: ``skyfactor spp`` reproduces RTKLIB's single-point solutions on every shared real recording.

Each case (the G+C+E run of every recording, and the G+R+C+E run of Nagoya: GLONASS with its FDMA channels
and its own clock) runs the CLI exactly as the acceptance criterion states and compares, over epochs both
solve, the 3D difference (median <= 0.05 m, 95th percentile <= 0.5 m), the solved-epoch sets (within 1 %), and
the horizontal RMS against the recording's truth (within 5 % of RTKLIB's).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from skyfactor.experiments.cli import main
from skyfactor.experiments.results.solution_io import read_pos
from skyfactor.gnss.frames import ecef_to_enu, llh_to_ecef

CASES = {
    "hk_tst_20190428_ublox_kinematic": ("COM3_190428_124409.obs", ["hksc1180.19n", "hksc1180.19b"]),
    "nagoya_static_20240624_mosaicx5": ("rover.obs", ["base.nav"]),
    "gsi0759_20050402_gps_static": ("07590920.05o", ["07590920.05n"]),
}


def _truth_ecef(folder: Path, week: np.ndarray, tow: np.ndarray) -> np.ndarray:
    """(N, 3) truth at each solution time (NaN where the recording has none)."""
    out = np.full((week.size, 3), np.nan)
    if (folder / "groundTruth_TST.csv").exists():
        t = np.loadtxt(folder / "groundTruth_TST.csv", delimiter=",")
        xyz = llh_to_ecef(np.stack([np.deg2rad(t[:, 2]), np.deg2rad(t[:, 3]), t[:, 4]], axis=1))
        key = dict(zip((t[:, 0] * 604800 + t[:, 1]).round().astype(np.int64), xyz, strict=True))
        for i, k in enumerate((week * 604800 + tow).round().astype(np.int64)):
            if k in key:
                out[i] = key[k]
    elif (folder / "rover_position.txt").exists():
        lat, lon, h = np.loadtxt(folder / "rover_position.txt")
        out[:] = llh_to_ecef([np.deg2rad(lat), np.deg2rad(lon), h])
    else:
        obs = next(folder.glob("*.05o"))
        for line in obs.read_text().splitlines():
            if "APPROX POSITION XYZ" in line:
                out[:] = [float(v) for v in line.split()[:3]]
                break
    return out


def _horizontal_rms(p: np.ndarray, truth: np.ndarray) -> float:
    ok = np.all(np.isfinite(truth), axis=1)
    enu = np.array([ecef_to_enu(a, b) for a, b in zip(p[ok], truth[ok], strict=True)])
    return float(np.sqrt(np.mean(np.sum(enu[:, :2] ** 2, axis=1))))


RUNS = [(name, "G,C,E", "rtklib_spp.pos") for name in sorted(CASES)] + [
    (
        "nagoya_static_20240624_mosaicx5",
        "G,R,C,E",
        "rtklib_spp_grce.pos",
    ),  # GLONASS: FDMA channels, own clock
]


@pytest.mark.parametrize(("name", "systems", "reference"), RUNS)
def test_spp_matches_rtklib(
    name: str, systems: str, reference: str, tmp_path: Path, real_data: Callable[..., Path]
) -> None:
    folder = real_data(name)
    ref_path = real_data(name, reference)
    obs, navs = CASES[name]
    out = tmp_path / "out.pos"
    args = [str(folder / obs), *[str(folder / n) for n in navs], "-o", str(out), "--ecef"]
    rc = main(["spp", *args, "--systems", systems, "--elev-mask-deg", "15", "--weighting", "rtklib", "-q"])
    assert rc == 0
    ours, ref = read_pos(out), read_pos(ref_path)
    ka = np.round(ours.week * 604800 + ours.tow_s, 1)
    kb = np.round(ref.week * 604800 + ref.tow_s, 1)
    _, ia, ib = np.intersect1d(ka, kb, return_indices=True)
    d = np.linalg.norm(ours.p_ecef_m[ia] - ref.p_ecef_m[ib], axis=1)
    assert np.median(d) <= 0.05
    assert np.percentile(d, 95) <= 0.5
    assert len(np.setxor1d(ka, kb)) <= 0.01 * len(kb)
    truth_a = _truth_ecef(folder, ours.week, ours.tow_s)
    truth_b = _truth_ecef(folder, ref.week, ref.tow_s)
    rms_ours = _horizontal_rms(ours.p_ecef_m, truth_a)
    rms_ref = _horizontal_rms(ref.p_ecef_m, truth_b)
    assert abs(rms_ours - rms_ref) <= 0.05 * rms_ref, (rms_ours, rms_ref)
