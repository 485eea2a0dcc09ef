"""The window at any output rate: 1, 5 and 10 Hz, irregular intervals, millisecond clock jumps (exact data)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from skyfactor.estimation.graph import RobustKernel
from skyfactor.estimation.records import AtmosphereSettings
from skyfactor.estimation.solution import EpochStatus
from skyfactor.estimation.window import WindowSettings, run_window
from skyfactor.estimation.wls import WlsSettings
from skyfactor.gnss.constants import C_MPS
from skyfactor.gnss.weighting import WeightingContext
from tests.synthetic_gnss import MakeDrive, records_subset


class UnitWeights:
    name = "unit"

    def variance_m2(self, ctx: WeightingContext) -> np.ndarray:
        return np.ones_like(ctx.el_rad)


WLS = WlsSettings(
    systems=("G", "C"), weighting=UnitWeights(), atmosphere=AtmosphereSettings(iono="off", tropo="off")
)
SETTINGS = WindowSettings(wls=WLS, kernel=RobustKernel.NONE, doppler_kernel=RobustKernel.NONE)


@pytest.mark.parametrize("interval_s", [1.0, 0.2, 0.1])
def test_every_rate_recovers_trajectory_velocity_and_drift(
    straight_drive: MakeDrive, interval_s: float
) -> None:
    table, p_true, v_true = straight_drive(n=40, interval_s=interval_s)
    assert np.allclose(np.diff(table.tow_s), interval_s)
    res = run_window(table, None, SETTINGS)
    assert res.solution.ok.all()
    assert np.max(np.linalg.norm(res.solution.p_ecef_m - p_true, axis=1)) < 1e-3
    # The motion and clock factors use the actual step: a 1-s step at 10 Hz would be off by metres per epoch.
    assert np.max(np.linalg.norm(res.v_ecef_mps[2:] - v_true[2:], axis=1)) < 1e-3
    np.testing.assert_allclose(res.drift_mps[2:], 60.0, atol=1e-3)


def test_irregular_intervals_are_bridged_with_their_own_steps(straight_drive: MakeDrive) -> None:
    table, p_true, v_true = straight_drive(n=40)
    dropped = np.array([3, 4, 9, 15, 16, 17, 25])  # steps of 1, 2, 3 and 4 s
    keep = ~np.isin(table.epoch_index, dropped)
    res = run_window(records_subset(table, keep), None, SETTINGS)
    sol = res.solution
    kept = np.setdiff1d(np.arange(40), dropped)
    assert sol.ok[kept].all()
    assert set(sol.status[dropped]) == {EpochStatus.NO_MEASUREMENTS.value}
    assert np.max(np.linalg.norm(sol.p_ecef_m[kept] - p_true[kept], axis=1)) < 1e-3
    assert np.max(np.linalg.norm(res.v_ecef_mps[kept[2:]] - v_true[kept[2:]], axis=1)) < 1e-3


def test_millisecond_clock_jump_at_5_hz_is_absorbed_by_the_clock(straight_drive: MakeDrive) -> None:
    table, p_true, _ = straight_drive(n=40, interval_s=0.2, clock_jump_at=20)
    res = run_window(table, None, SETTINGS)
    sol = res.solution
    assert sol.ok.all()
    assert np.max(np.linalg.norm(sol.p_ecef_m - p_true, axis=1)) < 1e-3  # not smeared into the position
    step = np.diff(sol.clock_m[:, 0])
    assert step[19] == pytest.approx(C_MPS * 1e-3 + 60.0 * 0.2, abs=1e-2)
    np.testing.assert_allclose(np.delete(step, 19), 60.0 * 0.2, atol=1e-3)


def test_window_covariance_does_not_shrink_with_the_rate(straight_drive: MakeDrive) -> None:
    """Correlated errors: the same 20 s of driving at 1 and 5 Hz end with a covariance of the same size."""
    rng = np.random.default_rng(11)
    traces = []
    for interval_s in (1.0, 0.2):
        n = round(20.0 / interval_s)
        table, _, _ = straight_drive(n=n, interval_s=interval_s, dop_noise_mps=0.05)
        # A per-satellite bias that drifts slowly (time-correlated multipath) plus a little white noise.
        bias = {s: rng.normal(0.0, 3.0) for s in np.unique(table.sat)}
        slope = {s: rng.normal(0.0, 0.1) for s in np.unique(table.sat)}
        t = table.tow_s[table.epoch_index] - table.tow_s[0]
        err = np.array([bias[s] + slope[s] * tt for s, tt in zip(table.sat, t, strict=True)])
        err += 0.3 * rng.standard_normal(err.size)
        res = run_window(replace(table, pr_m=table.pr_m + err), None, SETTINGS)
        assert res.noise is not None and res.noise.correlation_time_s > 5.0 * interval_s
        traces.append(float(np.trace(res.solution.cov_ecef_m2[-1])))
    assert traces[1] == pytest.approx(traces[0], rel=0.5)  # the smoother's own marginal: 4.4x less at 5 Hz
