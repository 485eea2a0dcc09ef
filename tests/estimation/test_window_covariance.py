"""The window's reported covariance: self-tuned for the recording's noise level and error correlation."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.estimation.graph import RobustKernel
from skyfactor.estimation.records import AtmosphereSettings
from skyfactor.estimation.window import WindowCovariance, WindowSettings, run_window
from skyfactor.estimation.wls import WlsSettings
from skyfactor.gnss.epoch import MeasurementTable
from skyfactor.gnss.weighting import WeightingContext
from tests.synthetic_gnss import MakeDrive


class UnitWeights:
    name = "unit"

    def variance_m2(self, ctx: WeightingContext) -> np.ndarray:
        return np.ones_like(ctx.el_rad)


WLS = WlsSettings(
    systems=("G", "C"), weighting=UnitWeights(), atmosphere=AtmosphereSettings(iono="off", tropo="off")
)
BASE = WindowSettings(wls=WLS, kernel=RobustKernel.NONE, doppler_kernel=RobustKernel.NONE)


def _with_errors(table: MeasurementTable, sigma_m: float, rho: float, seed: int) -> MeasurementTable:
    """Pseudoranges plus a per-satellite AR(1) error (1-s lag-one correlation ``rho``, sigma ``sigma_m``)."""
    rng = np.random.default_rng(seed)
    err = np.zeros(table.sat.shape[0])
    last: dict[str, float] = {}
    for i in range(table.n_epochs):
        for r in range(int(table.epoch_start[i]), int(table.epoch_start[i + 1])):
            s = str(table.sat[r])
            w = sigma_m * rng.standard_normal()
            err[r] = rho * last[s] + np.sqrt(1.0 - rho * rho) * w if s in last else w
            last[s] = err[r]
    return replace(table, pr_m=table.pr_m + err)


def test_correlated_covariance_keeps_the_estimate_and_grows_with_the_correlation(
    straight_drive: MakeDrive,
) -> None:
    table, _, _ = straight_drive(n=60, dop_noise_mps=0.05, seed=3)
    white = _with_errors(table, 2.0, 0.0, seed=4)
    slow = _with_errors(table, 2.0, 0.95, seed=4)
    out = {}
    for name, t in (("white", white), ("slow", slow)):
        a = run_window(t, None, replace(BASE, covariance=WindowCovariance.SMOOTHER))
        b = run_window(t, None, BASE)
        assert b.noise is not None
        np.testing.assert_array_equal(a.solution.p_ecef_m, b.solution.p_ecef_m)  # only the covariance changes
        ratio = np.trace(b.solution.cov_ecef_m2, axis1=1, axis2=2) / np.trace(
            a.solution.cov_ecef_m2, axis1=1, axis2=2
        )
        out[name] = (b.noise, float(np.median(ratio[10:])))
    (n_white, r_white), (n_slow, r_slow) = out["white"], out["slow"]
    # 2 m errors under unit weights: the variance factor is about 4 either way.
    assert n_white.variance_factor == pytest.approx(4.0, rel=0.35)
    assert n_slow.variance_factor == pytest.approx(4.0, rel=0.5)
    assert n_white.correlation_time_s < 1.0 < 5.0 < n_slow.correlation_time_s
    # White errors: the marginal only gets the noise level; persistent ones are not averaged away.
    assert r_white == pytest.approx(n_white.variance_factor, rel=0.3)
    assert r_slow > 3.0 * n_slow.variance_factor


def test_fixed_noise_settings_skip_the_tuning(straight_drive: MakeDrive) -> None:
    table, _, _ = straight_drive(n=10)
    res = run_window(table, None, replace(BASE, covariance=WindowCovariance.SMOOTHER))
    assert res.noise is None


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("pr_variance_factor", 0.0, "pr_variance_factor must be > 0"),
        ("pr_variance_factor", float("nan"), "pr_variance_factor must be >= 0 and finite"),
        ("pr_correlation_time_s", -1.0, "pr_correlation_time_s must be >= 0 and finite"),
        ("covariance", "correlated", "covariance must be a WindowCovariance"),
    ],
)
def test_noise_settings_are_validated(field: str, value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        WindowSettings(**{field: value})  # type: ignore[arg-type]
