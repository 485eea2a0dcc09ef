"""FOLIAGE records: used as LOS with the inflated variance of factors.noise.foliage_variance_m2."""

from __future__ import annotations

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.estimation.nlos import UncorrectedNlos, corrected_nlos, foliage_extra_variance_m2
from skyfactor.factors.noise import FoliageNoiseSettings, foliage_variance_m2
from skyfactor.perception.classes import Visibility

L, N, U, F = (int(Visibility.LOS), int(Visibility.NLOS), int(Visibility.UNKNOWN), int(Visibility.FOLIAGE))


def test_foliage_variance_limits() -> None:
    st = FoliageNoiseSettings(sigma_canopy_m=2.0, min_confidence=0.1)
    # a sure call adds the canopy's own error; doubt divides the information by c; below the clamp it stops
    np.testing.assert_allclose(
        foliage_variance_m2([9.0, 9.0, 9.0], [1.0, 0.5, 0.01], st), [13.0, 26.0, 130.0]
    )
    assert foliage_variance_m2(9.0, 1.0, FoliageNoiseSettings(sigma_canopy_m=0.0)) == pytest.approx(9.0)
    v = foliage_variance_m2(np.full(5, 4.0), np.linspace(0.2, 1.0, 5), st)
    assert np.all(np.diff(v) < 0)  # more confidence, less variance


def test_foliage_settings_and_confidences_are_checked() -> None:
    with pytest.raises(ConfigError, match="sigma_canopy_m must be a finite number >= 0 m"):
        FoliageNoiseSettings(sigma_canopy_m=-1.0)
    with pytest.raises(ConfigError, match=r"min_confidence must be in \(0, 1\]"):
        FoliageNoiseSettings(min_confidence=0.0)
    with pytest.raises(ConfigError, match=r"foliage confidence must be in \[0, 1\]"):
        foliage_variance_m2(4.0, 1.5)


def test_foliage_extra_variance_only_on_foliage_records() -> None:
    cls = np.array([L, F, N, U, F])
    conf = np.array([0.9, 1.0, 0.9, 0.0, np.nan])
    var = np.array([4.0, 9.0, 4.0, 4.0, np.nan])
    st = FoliageNoiseSettings(sigma_canopy_m=2.0, min_confidence=0.1)
    extra = foliage_extra_variance_m2(cls, conf, var, st)
    # record 4: unknown variance -> median of the known (4), NaN confidence -> the clamp 0.1
    np.testing.assert_allclose(extra, [0.0, 4.0, 0.0, 0.0, (4.0 + 4.0) / 0.1 - 4.0])
    with pytest.raises(ConfigError, match="one value per record"):
        foliage_extra_variance_m2(cls, conf[:2], var)


def test_corrected_nlos_uses_foliage_as_los_and_leaves_the_nlos_records_alone() -> None:
    rng = np.random.default_rng(7)
    m = 40
    cls = rng.choice([L, N, U, F], m)
    conf = rng.uniform(0.5, 1.0, m)
    delay = np.where(rng.random(m) < 0.6, rng.uniform(5.0, 40.0, m), np.nan)
    spread = rng.uniform(0.0, 2.0, m)
    var = rng.uniform(1.0, 30.0, m)
    st = FoliageNoiseSettings(sigma_canopy_m=3.0)
    for policy in UncorrectedNlos:
        with_f = corrected_nlos(cls, conf, delay, spread, var, uncorrected=policy, foliage_noise=st)
        as_los = corrected_nlos(np.where(cls == F, L, cls), conf, delay, spread, var, uncorrected=policy)
        fol = cls == F
        np.testing.assert_array_equal(with_f.foliage, fol)
        assert not np.any(with_f.exclude[fol]) and np.all(with_f.pr_offset_m[fol] == 0.0)
        np.testing.assert_allclose(with_f.var_m2[fol], (var[fol] + 9.0) / conf[fol])
        np.testing.assert_allclose(with_f.foliage_extra_m2[fol], (var[fol] + 9.0) / conf[fol] - var[fol])
        assert np.all(with_f.foliage_extra_m2[~fol] == 0.0)
        # everything but the foliage records is what it was when they were plain LOS
        for name in ("corrected", "uncorrected", "pr_offset_m", "exclude"):
            np.testing.assert_array_equal(getattr(with_f, name), getattr(as_los, name))
        np.testing.assert_array_equal(with_f.var_m2[~fol], as_los.var_m2[~fol])
        np.testing.assert_array_equal(with_f.var_extra_m2[~fol], as_los.var_extra_m2[~fol])


def test_foliage_outside_the_considered_records_is_not_inflated() -> None:
    cls = np.array([F, F])
    out = corrected_nlos(cls, [1.0, 1.0], [np.nan] * 2, [0.0] * 2, [4.0, 4.0], considered=[True, False])
    np.testing.assert_array_equal(out.foliage, [True, False])
    np.testing.assert_allclose(out.var_extra_m2, [FoliageNoiseSettings().sigma_canopy_m ** 2, 0.0])
