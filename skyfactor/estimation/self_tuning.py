"""Pseudorange noise tuned to the recording itself: a variance factor and a correlation time from WLS residuals.

A weighting template (C/N0 and elevation) fixes the *shape* of the pseudorange variances, not their level on a
given receiver, antenna and city; and urban pseudorange errors (multipath, NLOS, atmosphere, orbits) are not
white: the same reflection is seen at every epoch for tens of seconds. An estimator that treats them as white
and independent gains information at every epoch, so its covariance shrinks with the output rate and the
length of its window while its error does not. Two numbers, estimated from the epoch-wise WLS fit of the same
recording (no truth, nothing fitted on another drive), correct both:

- the a-posteriori variance factor of unit weight ``s^2`` (Koch, *Parameter Estimation and Hypothesis Testing
  in Linear Models*, 4.2), taken robustly (the median of ``chi2_k / dof_k`` over its median for honest weights,
  :func:`variance_factor`): the template variance times ``s^2`` is the variance the residuals actually show;
- the lag-one autocorrelation ``rho_1`` of the whitened residuals ``z = r / sigma`` of each satellite at
  consecutive epochs (pooled over satellites), taken as a first-order Gauss-Markov process: correlation time
  ``tau = -dt / ln(rho_1)`` with ``dt`` the median epoch interval.

With them a pseudorange at an epoch ``dt`` after the previous one carries the information of
``(1 - rho) / (1 + rho)`` independent measurements, ``rho = exp(-dt / tau)`` (the variance of the mean of a
long AR(1) sequence is ``(sigma^2 / N) (1 + rho) / (1 - rho)``): its variance is inflated by
``g(dt) = (1 + rho) / (1 - rho)`` (about ``2 tau / dt`` for ``dt << tau``; 1 for ``dt >> tau``). The same
bias seen five times a second is then worth what it is worth once a second, whatever the output rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "NoiseTuning",
    "correlation_inflation",
    "residual_correlation",
    "tune_noise",
    "variance_factor",
]

FloatArray = npt.NDArray[np.float64]

TAU_RANGE_S = (0.0, 3600.0)
"""Correlation times are clipped to this range [s] (one hour: broadcast orbit and ionosphere errors)."""
SCALE_RANGE = (0.01, 1e4)
"""Variance factors are clipped to this range."""


@dataclass(frozen=True)
class NoiseTuning:
    """The pseudorange noise parameters a recording's own residuals give (written to ``config.json``)."""

    variance_factor: float
    """``s^2``: template variance multiplier (1: the template is right)."""
    rho_1: float
    """Lag-one autocorrelation of a satellite's whitened residuals at the median epoch interval."""
    interval_s: float
    """Median epoch interval of the recording [s]."""
    correlation_time_s: float
    """``tau = -interval_s / ln(rho_1)`` [s] (0: white)."""
    epochs: int
    """Epochs with a redundant WLS fit the factor is taken over."""
    pairs: int
    """Residual pairs (same satellite, consecutive epochs) the autocorrelation is taken over."""


def variance_factor(chi2: npt.ArrayLike, dof: npt.ArrayLike) -> tuple[float, int]:
    """Robust ``s^2``: ``median_k(chi2_k / dof_k) / median_k(m(dof_k))`` over epochs with ``dof > 0`` and a
    finite ``chi2``, ``m(n) = (1 - 2 / (9 n))^3`` the median of ``chi2_n / n`` (Wilson-Hilferty), so that a
    recording whose template is right gives 1 and a few NLOS epochs do not set the level; (1.0, 0) when none.
    """
    c = np.asarray(chi2, dtype=np.float64)
    d = np.asarray(dof, dtype=np.float64)
    sel = np.isfinite(c) & (d > 0)
    if not np.any(sel):
        return 1.0, 0
    med_ref = float(np.median((1.0 - 2.0 / (9.0 * d[sel])) ** 3))
    s2 = float(np.median(c[sel] / d[sel])) / med_ref
    return float(np.clip(s2, *SCALE_RANGE)), int(sel.sum())


def residual_correlation(
    z: npt.ArrayLike, sat: npt.ArrayLike, t_s: npt.ArrayLike, interval_s: float
) -> tuple[float, int]:
    """Pooled lag-one autocorrelation of whitened residuals ``z`` ``(M,)`` of satellites ``sat`` at times ``t_s``.

    Pairs are the same satellite at consecutive epochs ``interval_s`` apart (within 10 %); each satellite's
    series is taken about zero (a residual's mean is its bias, the part that correlates). Returns
    ``(rho_1, pairs)``; (0.0, 0) when there is no pair.
    """
    zz = np.asarray(z, dtype=np.float64)
    ss = np.asarray(sat).astype(str)
    tt = np.asarray(t_s, dtype=np.float64)
    ok = np.isfinite(zz) & np.isfinite(tt)
    zz, ss, tt = zz[ok], ss[ok], tt[ok]
    if zz.size < 2 or not interval_s > 0.0:
        return 0.0, 0
    order = np.lexsort((tt, ss))
    zz, ss, tt = zz[order], ss[order], tt[order]
    nxt = (ss[1:] == ss[:-1]) & (np.abs(np.diff(tt) - interval_s) <= 0.1 * interval_s)
    a, b = zz[:-1][nxt], zz[1:][nxt]
    den = math.sqrt(float(np.sum(a * a)) * float(np.sum(b * b)))
    if a.size == 0 or den == 0.0:
        return 0.0, int(a.size)
    return float(np.clip(np.sum(a * b) / den, 0.0, 1.0)), int(a.size)


def correlation_inflation(dt_s: npt.ArrayLike, tau_s: float) -> FloatArray:
    """``g(dt) = (1 + rho) / (1 - rho)``, ``rho = exp(-dt / tau)``: variance inflation of a measurement taken
    ``dt`` after the previous one of a process with correlation time ``tau`` (1 where ``tau = 0``, ``dt``
    not finite or ``dt <= 0``, i.e. a first epoch)."""
    dt = np.asarray(dt_s, dtype=np.float64)
    out = np.ones(dt.shape)
    if not tau_s > 0.0:
        return out
    sel = np.isfinite(dt) & (dt > 0.0)
    rho = np.exp(-dt[sel] / tau_s)
    out[sel] = (1.0 + rho) / np.maximum(1.0 - rho, 1e-12)
    return out


def tune_noise(
    chi2: npt.ArrayLike,
    dof: npt.ArrayLike,
    z: npt.ArrayLike,
    sat: npt.ArrayLike,
    t_record_s: npt.ArrayLike,
    t_epoch_s: npt.ArrayLike,
) -> NoiseTuning:
    """:class:`NoiseTuning` from a WLS fit: per-epoch ``chi2`` and ``dof`` ``(E,)``, whitened residuals ``z``
    ``(M,)`` (NaN where a record was not used) with their satellites and epoch times, and the epoch times
    ``(E,)`` (for the median interval)."""
    s2, n_ep = variance_factor(chi2, dof)
    te = np.asarray(t_epoch_s, dtype=np.float64)
    steps = np.diff(te[np.isfinite(te)])
    steps = steps[steps > 0.0]
    interval = float(np.median(steps)) if steps.size else 0.0
    rho, pairs = residual_correlation(z, sat, t_record_s, interval)
    if rho <= 0.0 or interval <= 0.0:
        tau = 0.0
    elif rho >= 1.0:
        tau = TAU_RANGE_S[1]
    else:
        tau = float(np.clip(-interval / math.log(rho), *TAU_RANGE_S))
    return NoiseTuning(
        variance_factor=s2, rho_1=rho, interval_s=interval, correlation_time_s=tau, epochs=n_ep, pairs=pairs
    )
