"""The corrected-NLOS noise inflation at its limits."""

from __future__ import annotations

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.factors import NlosNoiseSettings, candidate_delay_spread_m, nlos_variance_m2

SET = NlosNoiseSettings(sigma_correction_m=1.5, min_confidence=1e-4)


def test_certain_nlos_with_one_reflector_adds_only_the_correction_error() -> None:
    out = nlos_variance_m2(4.0, 30.0, 1.0, candidate_delay_spread_m([30.0]), SET)
    assert out.var_class_m2 == pytest.approx(0.0)
    assert out.var_reflector_m2 == pytest.approx(1.5**2)
    assert out.var_m2 == pytest.approx(4.0 + 1.5**2)


def test_doubt_approaches_an_unusable_measurement() -> None:
    c = np.array([1.0, 0.9, 0.5, 0.1, 1e-3, 0.0])
    out = nlos_variance_m2(4.0, 30.0, c, 0.0, SET)
    assert np.all(np.diff(out.var_m2) > 0.0)  # less confidence, more variance
    assert out.var_m2[-1] > 1e4 * out.var_m2[0]  # c -> 0: sigma ~ 100x
    # The mixture view: at c = 0.5 the doubt is of the size of the delay itself.
    assert out.var_class_m2[2] == pytest.approx(4.0 + 1.5**2 + 30.0**2)
    np.testing.assert_allclose(out.var_m2, out.var_wls_m2 + out.var_class_m2 + out.var_reflector_m2)


def test_reflector_spread_inflates() -> None:
    s = candidate_delay_spread_m([20.0, 30.0])
    assert s == pytest.approx(5.0)
    assert candidate_delay_spread_m([20.0, 30.0], [1.0, 0.0]) == pytest.approx(0.0)
    out = nlos_variance_m2(4.0, 25.0, 1.0, s, SET)
    assert out.var_reflector_m2 == pytest.approx(1.5**2 + 25.0)


def test_bad_inputs_are_reported() -> None:
    with pytest.raises(ConfigError, match=r"NLOS confidence must be in \[0, 1\]"):
        nlos_variance_m2(4.0, 10.0, 1.2)
    with pytest.raises(ConfigError, match="min_confidence must be in"):
        NlosNoiseSettings(min_confidence=0.0)
    with pytest.raises(ConfigError, match="candidate weights must be 2 non-negative"):
        candidate_delay_spread_m([1.0, 2.0], [-1.0, 1.0])
