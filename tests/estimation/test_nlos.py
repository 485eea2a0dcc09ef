"""The corrected-NLOS composition shared by ``wls-nc``, ``fg-nc`` and ``window``."""

from __future__ import annotations

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.estimation.nlos import UncorrectedNlos, corrected_nlos, exclusion_keeping_redundancy
from skyfactor.factors.noise import NlosNoiseSettings, nlos_variance_m2
from skyfactor.perception.classes import Visibility

V = Visibility
# records: LOS, NLOS with a delay, NLOS without, unknown with a (stray) delay, NLOS with a delay
CLS = np.array([V.LOS, V.NLOS, V.NLOS, V.UNKNOWN, V.NLOS], dtype=np.int8)
CONF = np.array([0.9, 0.8, 0.7, 0.0, 0.95])
DELAY = np.array([np.nan, 12.0, np.nan, 5.0, 30.0])
SPREAD = np.array([np.nan, 2.0, np.nan, np.nan, np.nan])
VAR = np.array([4.0, 9.0, 16.0, 25.0, 1.0])


def test_corrections_offsets_and_variances() -> None:
    c = corrected_nlos(
        CLS, CONF, DELAY, SPREAD, VAR, uncorrected=UncorrectedNlos.KEEP, uncorrected_sigma_m=30.0
    )
    assert c.corrected.tolist() == [False, True, False, False, True]
    assert c.uncorrected.tolist() == [False, False, True, False, False]
    np.testing.assert_array_equal(c.pr_offset_m, [0.0, 12.0, 0.0, 0.0, 30.0])
    assert not c.exclude.any()
    nn = nlos_variance_m2(VAR[[1, 4]], DELAY[[1, 4]], CONF[[1, 4]], [2.0, 0.0])
    np.testing.assert_array_equal(c.var_m2[[1, 4]], nn.var_m2)
    np.testing.assert_array_equal(c.var_extra_m2[[1, 4]], nn.var_m2 - nn.var_wls_m2)
    assert c.var_extra_m2[2] == 900.0 and c.var_m2[2] == 16.0 + 900.0
    np.testing.assert_array_equal(c.var_m2[[0, 3]], VAR[[0, 3]])  # LOS and unknown untouched
    np.testing.assert_array_equal(c.var_extra_m2[[0, 3]], 0.0)


def test_exclude_policy_leaves_the_uncorrected_out() -> None:
    c = corrected_nlos(
        CLS, CONF, DELAY, SPREAD, VAR, uncorrected=UncorrectedNlos.EXCLUDE, uncorrected_sigma_m=30.0
    )
    assert c.exclude.tolist() == [False, False, True, False, False]
    assert c.var_extra_m2[2] == 0.0 and c.var_m2[2] == VAR[2]  # left out: no variance to inflate
    assert corrected_nlos(CLS, CONF, DELAY, SPREAD, VAR, uncorrected="exclude").exclude[2]


def test_nan_confidence_counts_as_zero() -> None:
    """fg-nc used to pass a NaN confidence on to the noise model, which refused it; window counted it as 0."""
    conf = CONF.copy()
    conf[1] = np.nan
    c = corrected_nlos(CLS, conf, DELAY, SPREAD, VAR)
    zero = corrected_nlos(CLS, np.where(np.isnan(conf), 0.0, conf), DELAY, SPREAD, VAR)
    np.testing.assert_array_equal(c.var_m2, zero.var_m2)
    settings = NlosNoiseSettings()
    assert c.var_m2[1] == pytest.approx(nlos_variance_m2(9.0, 12.0, settings.min_confidence, 2.0).var_m2)
    assert c.var_m2[1] > 1000.0 * VAR[1]  # trusted at the minimum: hugely inflated, still finite
    assert np.isfinite(c.var_m2[1]) and c.pr_offset_m[1] == 12.0


def test_noise_settings_are_used() -> None:
    """fg-nc used to ignore the noise settings; now every caller passes them."""
    loose = NlosNoiseSettings(sigma_correction_m=5.0)
    a = corrected_nlos(CLS, CONF, DELAY, SPREAD, VAR)
    b = corrected_nlos(CLS, CONF, DELAY, SPREAD, VAR, noise=loose)
    assert np.all(b.var_m2[a.corrected] > a.var_m2[a.corrected])
    np.testing.assert_array_equal(b.var_m2[4], nlos_variance_m2(VAR[4], DELAY[4], CONF[4], 0.0, loose).var_m2)


def test_unknown_variances_take_the_median_or_a_default() -> None:
    var = VAR.copy()
    var[1] = np.nan
    c = corrected_nlos(CLS, CONF, DELAY, SPREAD, var)
    med = float(np.median(var[np.isfinite(var)]))
    assert c.var_m2[1] == pytest.approx(float(nlos_variance_m2(med, 12.0, 0.8, 2.0).var_m2))
    none = corrected_nlos(CLS, CONF, DELAY, SPREAD, np.full(5, np.nan))
    assert none.var_m2[1] == pytest.approx(float(nlos_variance_m2(25.0, 12.0, 0.8, 2.0).var_m2))
    assert np.isnan(none.var_m2[0])  # not corrected: left as it was


def test_considered_mask() -> None:
    c = corrected_nlos(CLS, CONF, DELAY, SPREAD, VAR, considered=np.array([1, 1, 1, 1, 0], bool))
    assert c.corrected.tolist() == [False, True, False, False, False]
    assert c.pr_offset_m[4] == 0.0


def test_bad_inputs_are_clear_errors() -> None:
    with pytest.raises(
        ConfigError, match=r"corrected_nlos: reflection_delay_m must have one value per record \(5\)"
    ):
        corrected_nlos(CLS, CONF, DELAY[:3], SPREAD, VAR)
    with pytest.raises(ConfigError, match="uncorrected_sigma_m must be a finite number >= 0 m, got -1"):
        corrected_nlos(CLS, CONF, DELAY, SPREAD, VAR, uncorrected_sigma_m=-1.0)
    with pytest.raises(ValueError, match="'drop' is not a valid UncorrectedNlos"):
        corrected_nlos(CLS, CONF, DELAY, SPREAD, VAR, uncorrected="drop")


@pytest.mark.parametrize("policy", list(UncorrectedNlos))
def test_policy_round_trips(policy: UncorrectedNlos) -> None:
    assert UncorrectedNlos(policy.value) is policy


def test_exclusion_keeps_two_degrees_of_freedom_per_epoch() -> None:
    """Epoch 0: 8 usable GPS records, 2 to exclude -> 6 left for 4 unknowns (2 dof): excluded. Epoch 1: 7 usable
    G + C records (5 unknowns), 1 to exclude -> 6 left, 1 dof: kept. Unusable records never count."""
    ep = np.array([0] * 9 + [1] * 7)
    system = np.array(["G"] * 9 + ["G"] * 4 + ["C"] * 3)
    usable = np.ones(16, dtype=bool)
    usable[8] = False  # not usable: neither counted nor changed
    exclude = np.zeros(16, dtype=bool)
    exclude[[0, 1, 9]] = True
    kept = exclusion_keeping_redundancy(exclude, usable, ep, system, 2)
    assert np.flatnonzero(kept).tolist() == [0, 1]
    assert np.flatnonzero(exclusion_keeping_redundancy(exclude, usable, ep, system, 2, min_redundancy=1)).tolist() == [
        0, 1, 9,
    ]  # fmt: skip
    loose = corrected_nlos(CLS, CONF, DELAY, SPREAD, VAR, uncorrected=UncorrectedNlos.EXCLUDE_IF_REDUNDANT)
    assert np.array_equal(
        loose.exclude, corrected_nlos(CLS, CONF, DELAY, SPREAD, VAR, uncorrected="exclude").exclude
    )
