"""Tests of the sky classifier models and settings (:mod:`skyfactor.perception.sky_models`)."""

from __future__ import annotations

import math

import pytest

from skyfactor.errors import ConfigError
from skyfactor.perception.sky_models import (
    DEFAULT_SKY_WEIGHTS,
    FEATURE_NAMES,
    N_LINEAR_WEIGHTS,
    N_QUADRATIC_WEIGHTS,
    RENDERED_SKY_WEIGHTS,
    SKY_MODEL_NAMES,
    SKY_MODELS,
    SkyClass,
    SkyMethod,
    SkySettings,
    sky_settings_for,
)


def test_weight_counts_follow_the_features() -> None:
    nf = len(FEATURE_NAMES) - 1  # without the bias
    assert FEATURE_NAMES[-1] == "bias"
    assert N_LINEAR_WEIGHTS == nf + 1
    assert N_QUADRATIC_WEIGHTS == nf + nf * (nf + 1) // 2 + 1  # features, products f_i f_j (i <= j), bias
    assert len(DEFAULT_SKY_WEIGHTS) == N_LINEAR_WEIGHTS
    assert len(RENDERED_SKY_WEIGHTS) == N_QUADRATIC_WEIGHTS


@pytest.mark.parametrize("name", sorted(SKY_MODELS))
def test_every_named_model_gives_settings_with_its_weights(name: str) -> None:
    st = sky_settings_for(name)
    assert st.weights is SKY_MODELS[name]
    assert len(st.weights) in (N_LINEAR_WEIGHTS, N_QUADRATIC_WEIGHTS)
    assert all(math.isfinite(w) for w in st.weights)
    assert st == SkySettings(weights=SKY_MODELS[name])


def test_default_settings_use_the_urban_model() -> None:
    assert SkySettings().weights == SKY_MODELS["urban"] == DEFAULT_SKY_WEIGHTS


def test_unknown_model_is_named_with_the_known_ones() -> None:
    with pytest.raises(ConfigError, match=r"unknown sky model 'indoor'; known: learned, rendered, urban"):
        sky_settings_for("indoor")


@pytest.mark.parametrize("method", list(SkyMethod))
def test_sky_method_round_trips_through_its_name(method: SkyMethod) -> None:
    assert SkyMethod(method.value) is method
    assert SkyMethod(str(method)) is method


@pytest.mark.parametrize("name", SKY_MODEL_NAMES)
def test_every_model_name_gives_settings_the_dataset_loader_accepts(name: str) -> None:
    st = sky_settings_for(name)
    assert (st.network != "") == (name == "learned")
    if name in SKY_MODELS:
        assert st.weights is SKY_MODELS[name]


def test_sky_classes_and_their_mask_values() -> None:
    assert [int(c) for c in SkyClass] == [0, 1, 2]
    assert {c.name: c.mask_value for c in SkyClass} == {"SKY": 255, "VEGETATION": 128, "BUILDING": 0}
