"""Realism guard (loose bounds around the paper's figures; the full report is benchmarks/bench_simulate.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from skyfactor.experiments.simulation import Simulator, load_scene, signal_stats


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "nlos_range", "err_min_m"),
    [("canyon-regular", (0.5, 0.92), 8.0), ("canyon-irregular", (0.35, 0.75), 6.0)],
)
def test_canyon_statistics_are_urban(
    tmp_path: Path, name: str, nlos_range: tuple[float, float], err_min_m: float
) -> None:
    from skyfactor.estimation.wls import WlsSettings
    from skyfactor.experiments.simulation.recording import write_gnss_files
    from skyfactor.experiments.spp import run_spp
    from skyfactor.gnss.frames import ecef_to_enu
    from skyfactor.gnss.weighting import Cn0ElevationWeighting

    sim = Simulator(load_scene(name), 120, seed=2024)
    rec = sim.run_gnss()
    s = signal_stats(rec)
    assert nlos_range[0] <= s["nlos_fraction"] <= nlos_range[1]
    assert 8.0 <= s["received_mean"] <= 16.0
    files = write_gnss_files(sim, rec, tmp_path)
    sol = run_spp(
        files["obs"], [files["nav"]], WlsSettings(systems=("G", "C"), weighting=Cn0ElevationWeighting())
    )
    truth = sim.model.enu_to_ecef(sim.trajectory.at(rec.t_rel_s).p_enu_m)
    enu = np.array([ecef_to_enu(p, t) for p, t in zip(sol.solution.p_ecef_m, truth, strict=True)])
    err = np.hypot(enu[:, 0], enu[:, 1])
    assert float(np.nanmean(err)) > err_min_m  # far from the open-sky noise level
