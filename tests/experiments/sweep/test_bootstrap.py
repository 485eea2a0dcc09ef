"""The moving-block bootstrap of paired comparisons (skyfactor.experiments.sweep.bootstrap)."""

from __future__ import annotations

import numpy as np
import pytest

from skyfactor.experiments.sweep.bootstrap import (
    block_length,
    block_variance,
    extrapolated_variance,
    moving_block_indices,
    paired_comparison,
)


def _ar1(rng: np.random.Generator, n: int, phi: float, sigma: float) -> np.ndarray:
    """A stationary AR(1) series: x_t = phi x_{t-1} + e_t, e_t ~ N(0, sigma^2)."""
    e = rng.normal(0.0, sigma, n)
    x = np.empty(n)
    x[0] = e[0] / np.sqrt(1.0 - phi * phi)
    for t in range(1, n):
        x[t] = phi * x[t - 1] + e[t]
    return x


def test_the_95_percent_interval_covers_a_known_mean_difference_in_93_to_97_percent_of_200_trials() -> None:
    # two AR(1) error series (phi = 0.7, 500 epochs) whose means differ by exactly -2 m; measured over 1000
    # trials (seed 99) the coverage is 0.944 here, 0.939 at 300 epochs, 0.954 at 1000 epochs with phi = 0.8
    rng = np.random.default_rng(17)
    trials, n, phi, truth = 200, 500, 0.7, -2.0
    hits = 0
    for k in range(trials):
        a = 10.0 + _ar1(rng, n, phi, 2.0)
        b = 12.0 + _ar1(rng, n, phi, 3.0)
        c = paired_comparison(a, b, resamples=1000, seed=k)
        hits += c.d_mean_lo_m <= truth <= c.d_mean_hi_m
    assert 0.93 <= hits / trials <= 0.97, hits / trials


def test_the_interval_is_much_wider_than_an_iid_one_on_correlated_epochs() -> None:
    # strongly correlated series (phi = 0.9): the i.i.d. interval 2 x 1.96 sd / sqrt(n) is ~4.4 x too narrow
    rng = np.random.default_rng(3)
    a, b = 5.0 + _ar1(rng, 400, 0.9, 1.0), 5.0 + _ar1(rng, 400, 0.9, 1.0)
    c = paired_comparison(a, b, resamples=500, seed=1)
    iid_width = 2.0 * 1.96 * float(np.std(a - b)) / np.sqrt(400)
    assert c.block_length >= 10
    assert (c.d_mean_hi_m - c.d_mean_lo_m) > 2.5 * iid_width


def test_block_length_grows_with_the_correlation_and_is_one_for_white_noise() -> None:
    rng = np.random.default_rng(5)
    white = rng.normal(size=500)
    lengths = [block_length(_ar1(np.random.default_rng(5), 500, phi, 1.0)) for phi in (0.3, 0.7, 0.95)]
    assert block_length(white) <= 2
    assert lengths == sorted(lengths) and lengths[-1] > lengths[0]
    assert lengths[-1] <= int(np.ceil(3 * np.sqrt(500)))  # clamped to min(3 sqrt(n), n / 3)
    assert block_length(np.ones(50)) == 1 and block_length([1.0, 2.0]) == 1


def test_the_extrapolated_variance_removes_the_block_truncation_bias() -> None:
    # AR(1) phi = 0.8: the variance of the mean is sigma^2 / (1 - phi)^2 / n; V(L) is biased low, the
    # extrapolation much less (averaged over 100 series)
    phi, n, length = 0.8, 600, 12
    true_var = 1.0 / (1.0 - phi) ** 2 / n
    rng = np.random.default_rng(8)
    v1, vx = [], []
    for _ in range(100):
        x = _ar1(rng, n, phi, 1.0)
        v1.append(block_variance(x, length))
        vx.append(extrapolated_variance(x, length))
    assert np.mean(v1) < 0.85 * true_var
    assert abs(np.mean(vx) / true_var - 1.0) < abs(np.mean(v1) / true_var - 1.0) / 2.0


def test_blocks_are_consecutive_epochs_within_the_series() -> None:
    idx = moving_block_indices(23, 5, 50, np.random.default_rng(0))
    assert idx.shape == (50, 23)
    assert idx.min() >= 0 and idx.max() <= 22
    blocks = idx[:, :20].reshape(50, 4, 5)
    assert np.all(np.diff(blocks, axis=2) == 1)


def test_rms_difference_and_outcome_of_a_clear_win() -> None:
    rng = np.random.default_rng(2)
    b = 20.0 + _ar1(rng, 200, 0.5, 2.0)
    a = 0.5 * b  # the method halves every error
    c = paired_comparison(a, b, resamples=500, seed=0)
    rms_b = float(np.sqrt(np.mean(b**2)))
    assert c.d_rms_2d_m == pytest.approx(-0.5 * rms_b, rel=1e-12)
    assert c.d_rms_lo_m <= c.d_rms_2d_m <= c.d_rms_hi_m < 0.0
    assert c.outcome == "win" and c.n_epochs == 200
    same = paired_comparison(b, b, resamples=100, seed=0)
    assert same.outcome == "tie" and same.d_mean_2d_m == 0.0


def test_same_seed_same_interval_and_bad_input_is_refused() -> None:
    rng = np.random.default_rng(4)
    a, b = _ar1(rng, 80, 0.6, 1.0), _ar1(rng, 80, 0.6, 1.0)
    assert paired_comparison(a, b, seed=9) == paired_comparison(a, b, seed=9)
    with pytest.raises(ValueError, match="one length"):
        paired_comparison(a, b[:-1])
    with pytest.raises(ValueError, match="at least 4 paired epochs"):
        paired_comparison(a[:3], b[:3])
    with pytest.raises(ValueError, match="finite"):
        paired_comparison(np.r_[a[:-1], np.nan], b)
