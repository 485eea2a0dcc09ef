"""Paired comparisons of two error series over the same epochs: a moving-block bootstrap.

Neighbouring 1-Hz epochs are strongly correlated (the same buildings, the same satellites), so an i.i.d.
bootstrap over epochs would give intervals far too narrow. The moving-block bootstrap (Künsch 1989) resamples
overlapping blocks of ``L`` consecutive epochs, which keeps the dependence within a block.

For a method's 2D errors ``a_t`` and the baseline's ``b_t`` on the same ``n`` epochs (both solved, with
truth), the statistics are

- ``d_mean = mean(a) - mean(b)`` (the mean of the paired differences ``d_t = a_t - b_t``), and
- ``d_rms = sqrt(mean(a^2)) - sqrt(mean(b^2))``,

each with a 95 % interval from ``B`` resamples that draw the same blocks for both series (so the pairing is
kept). The block length is chosen from the difference series ``d_t`` by the automatic rule of Politis and
White (2004) with the correction of Patton, Politis and White (2009) (:func:`block_length`):
``L = (2 G^2 / D)^(1/3) n^(1/3)``, ``G = sum_k w(k/M) |k| R(k)``, ``D = 4/3 (sum_k w(k/M) R(k))^2`` with the
flat-top window ``w`` and the sample autocovariances ``R``, clamped to ``[1, min(3 sqrt(n), n/3)]``.

The interval is the *basic* (hybrid) bootstrap interval centred on the resamples' own mean:
``[t - q_0.975(t* - mean t*), t - q_0.025(t* - mean t*)]``; the centring removes the moving-block bootstrap's
known bias at the series ends (epochs near either end fall into fewer blocks). Checked on AR(1) series with a
known mean difference (``tests/experiments/sweep/test_bootstrap.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["PairedComparison", "block_length", "moving_block_indices", "paired_comparison"]

FloatArray = npt.NDArray[np.float64]


def _flat_top(t: FloatArray) -> FloatArray:
    a = np.abs(t)
    return np.where(a <= 0.5, 1.0, np.where(a <= 1.0, 2.0 * (1.0 - a), 0.0))


def block_length(x: npt.ArrayLike) -> int:
    """Automatic block length of the moving-block bootstrap for the mean of ``x`` (module docstring) [epochs].

    1 for a series of fewer than 8 values or without variance.
    """
    v = np.asarray(x, dtype=np.float64)
    n = v.size
    if n < 8:
        return 1
    v = v - v.mean()
    var = float(np.dot(v, v)) / n
    if not var > 0.0:
        return 1
    kn = max(5, math.ceil(math.log10(n)))
    m_max = min(math.ceil(math.sqrt(n)) + kn, n - 1)
    b_max = max(1, math.ceil(min(3.0 * math.sqrt(n), n / 3.0)))
    acov = np.array([float(np.dot(v[: n - k], v[k:])) / n for k in range(m_max + 1)])
    rho = acov[1:] / acov[0]
    threshold = 2.0 * math.sqrt(math.log10(n) / n)
    small = np.abs(rho) < threshold
    m_hat = None
    for m in range(1, m_max - kn + 2):  # the first lag after which kn autocorrelations in a row are small
        if bool(np.all(small[m - 1 : m - 1 + kn])):
            m_hat = m - 1
            break
    m_big = m_max if m_hat is None else min(max(2 * m_hat, 1), m_max)
    k = np.arange(-m_big, m_big + 1)
    w = _flat_top(k / m_big)
    r = acov[np.abs(k)]
    g = float(np.sum(w * np.abs(k) * r))
    s = float(np.sum(w * r))
    d = (4.0 / 3.0) * s * s
    if not d > 0.0:
        return 1
    b = (2.0 * g * g / d) ** (1.0 / 3.0) * n ** (1.0 / 3.0)
    return int(min(max(round(b), 1), b_max))


def _block_means(x: FloatArray, length: int) -> FloatArray:
    """Means of all ``n - length + 1`` overlapping blocks of ``x``."""
    cs = np.concatenate([[0.0], np.cumsum(x)])
    return (cs[length:] - cs[:-length]) / length


def block_variance(x: npt.ArrayLike, length: int) -> float:
    """Variance of the mean of ``x`` from the overlapping blocks of ``length`` epochs (what the moving-block
    bootstrap's resampled means scatter by), with the centring corrected:
    ``V(L) = L / n mean_i (B_i - mean x)^2 / (1 - L / n)``."""
    v = np.asarray(x, dtype=np.float64)
    n = v.size
    length = max(1, min(int(length), n - 1))
    b = _block_means(v, length)
    return float(np.mean((b - v.mean()) ** 2)) * length / n / (1.0 - length / n)


def extrapolated_variance(x: npt.ArrayLike, length: int) -> float:
    """Variance of the mean of ``x`` with the block-truncation bias removed: ``V(L)`` errs by ``-C / L`` (the
    autocovariances beyond a block are lost), so ``(2L V(2L) - L V(L)) / L`` (Richardson) cancels it; never
    below ``V(L)``."""
    v = np.asarray(x, dtype=np.float64)
    n = v.size
    v1 = block_variance(v, length)
    l2 = min(2 * length, n // 2)
    if l2 <= length:
        return v1
    v2 = block_variance(v, l2)
    return max(v1, (l2 * v2 - length * v1) / (l2 - length))


def moving_block_indices(
    n: int, length: int, resamples: int, rng: np.random.Generator
) -> npt.NDArray[np.intp]:
    """``(resamples, n)`` epoch indices: ``ceil(n / length)`` blocks of ``length`` consecutive epochs each,
    starting uniformly in ``0 .. n - length``, concatenated and cut to ``n``."""
    length = max(1, min(int(length), n))
    n_blocks = math.ceil(n / length)
    starts = rng.integers(0, n - length + 1, size=(resamples, n_blocks))
    idx = (starts[:, :, None] + np.arange(length)[None, None, :]).reshape(resamples, n_blocks * length)
    return idx[:, :n]


@dataclass(frozen=True)
class PairedComparison:
    """A method against the baseline on the same epochs (module docstring); errors in metres."""

    n_epochs: int
    """Epochs compared (both solved, with truth)."""
    block_length: int
    """Moving-block length ``L`` [epochs]."""
    resamples: int
    """Bootstrap resamples ``B``."""
    d_mean_2d_m: float
    """``mean(a) - mean(b)`` [m] (negative: the method is better)."""
    d_mean_lo_m: float
    """Lower end of its 95 % interval [m]."""
    d_mean_hi_m: float
    """Upper end of its 95 % interval [m]."""
    d_rms_2d_m: float
    """``rms(a) - rms(b)`` [m]."""
    d_rms_lo_m: float
    """Lower end of its 95 % interval [m]."""
    d_rms_hi_m: float
    """Upper end of its 95 % interval [m]."""

    @property
    def outcome(self) -> str:
        """``win`` when the mean difference's interval lies below 0, ``loss`` above 0, else ``tie``."""
        if self.d_mean_hi_m < 0.0:
            return "win"
        if self.d_mean_lo_m > 0.0:
            return "loss"
        return "tie"


def _studentized_interval(
    t: float, boot: FloatArray, boot_se: FloatArray, se: float, level: float
) -> tuple[float, float]:
    ok = boot_se > 0.0
    if se == 0.0 or not np.any(ok):
        return t, t
    z = (boot[ok] - boot[ok].mean()) / boot_se[ok]
    lo_q, hi_q = np.quantile(z, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return t - float(hi_q) * se, t - float(lo_q) * se


def paired_comparison(
    a_m: npt.ArrayLike,
    b_m: npt.ArrayLike,
    *,
    resamples: int = 2000,
    seed: int = 0,
    level: float = 0.95,
    length: int | None = None,
) -> PairedComparison:
    """Compare the error series ``a_m`` (a method) with ``b_m`` (the baseline), epoch by epoch (module
    docstring). ``length``: the block length (None: :func:`block_length` of ``a - b``). Needs >= 4 epochs."""
    a = np.asarray(a_m, dtype=np.float64)
    b = np.asarray(b_m, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"paired_comparison: a and b must be 1-D of one length, got {a.shape} and {b.shape}")
    if a.size < 4:
        raise ValueError(f"paired_comparison: needs at least 4 paired epochs, got {a.size}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("paired_comparison: the error series must be finite")
    if resamples < 10:
        raise ValueError(f"paired_comparison: needs at least 10 resamples, got {resamples}")
    n = a.size
    d = a - b
    ell = block_length(d) if length is None else int(length)
    ell = max(1, min(ell, n // 2))
    k = math.ceil(n / ell)
    starts = np.random.default_rng(seed).integers(0, n - ell + 1, size=(resamples, k))
    a2, b2 = a * a, b * b
    rms_a, rms_b = math.sqrt(float(a2.mean())), math.sqrt(float(b2.mean()))
    # the RMS difference's influence series (its linearisation), for its standard errors
    psi = (a2 - a2.mean()) / (2.0 * max(rms_a, 1e-300)) - (b2 - b2.mean()) / (2.0 * max(rms_b, 1e-300))
    bd, bpsi = _block_means(d, ell)[starts], _block_means(psi, ell)[starts]
    boot_mean = bd.mean(axis=1)
    boot_rms = np.sqrt(_block_means(a2, ell)[starts].mean(axis=1)) - np.sqrt(
        _block_means(b2, ell)[starts].mean(axis=1)
    )
    sqrt_k = math.sqrt(k)
    se_mean = math.sqrt(max(extrapolated_variance(d, ell), 0.0))
    se_rms = math.sqrt(max(extrapolated_variance(psi, ell), 0.0))
    d_mean = float(d.mean())
    d_rms = rms_a - rms_b
    m_lo, m_hi = _studentized_interval(d_mean, boot_mean, bd.std(axis=1, ddof=1) / sqrt_k, se_mean, level)
    r_lo, r_hi = _studentized_interval(d_rms, boot_rms, bpsi.std(axis=1, ddof=1) / sqrt_k, se_rms, level)
    return PairedComparison(n, ell, resamples, d_mean, m_lo, m_hi, d_rms, r_lo, r_hi)
