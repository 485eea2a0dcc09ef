"""Process models between consecutive states: white-noise acceleration on (p, v) and the receiver clocks.

Both are linear, so their Jacobians are constant and the factors are exact at any linearisation point.

- :func:`wna_factor`: ``r = [p1 - p0 - v0 dt ; v1 - v0]`` (6,), covariance of the continuous white-noise
  acceleration with spectral density ``Q_a`` [m^2/s^3]::

      Q = [[dt^3/3 Q_a, dt^2/2 Q_a], [dt^2/2 Q_a, dt Q_a]],   Q_a = R^T diag(q_h, q_h, q_v) R

  with ``R`` the ECEF-to-ENU rotation at the reference position (horizontal and vertical densities apart).
- :func:`clock_factor`: per constellation ``s`` a clock bias ``b_s`` [m] driven by the common drift ``d`` [m/s],
  ``r = [b1_s - b0_s - d0 dt for each s ; d1 - d0]``, with random walks on each bias (``q_b`` [m^2/s]) and on
  the drift (``q_d`` [m^2/s^3]); the drift's integral is common to all biases, so the covariance is full::

      cov(b_s, b_t) = q_d dt^3/3 + [s == t] q_b dt,  cov(b_s, d) = q_d dt^2/2,  var(d) = q_d dt

Keys: positions and velocities ``Point3`` (ECEF m, m/s), clocks and drift 1-vectors (m, m/s).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

if TYPE_CHECKING:
    import gtsam

__all__ = ["clock_covariance", "clock_factor", "wna_covariance", "wna_factor"]

FloatArray = npt.NDArray[np.float64]


def wna_covariance(dt_s: float, q_enu_m2ps3: npt.ArrayLike, rot_enu_ecef: FloatArray) -> FloatArray:
    """(6, 6) covariance of ``[p1 - p0 - v0 dt ; v1 - v0]`` in ECEF for white-noise acceleration.

    ``q_enu_m2ps3`` (3,) spectral densities along east, north, up [m^2/s^3]; ``rot_enu_ecef`` (3, 3) maps ECEF
    vectors to ENU.
    """
    if not dt_s > 0.0:
        raise ConfigError(f"motion model needs a positive time step, got dt = {dt_s} s")
    q = np.asarray(q_enu_m2ps3, dtype=np.float64)
    if q.shape != (3,) or np.any(q <= 0.0):
        raise ConfigError(f"process noise densities must be 3 positive numbers (E, N, U), got {q.tolist()}")
    qa = rot_enu_ecef.T @ np.diag(q) @ rot_enu_ecef
    cov = np.empty((6, 6))
    cov[:3, :3] = dt_s**3 / 3.0 * qa
    cov[:3, 3:] = dt_s**2 / 2.0 * qa
    cov[3:, :3] = dt_s**2 / 2.0 * qa
    cov[3:, 3:] = dt_s * qa
    return cov


def wna_factor(
    key_p0: int,
    key_v0: int,
    key_p1: int,
    key_v1: int,
    dt_s: float,
    q_enu_m2ps3: npt.ArrayLike,
    rot_enu_ecef: FloatArray,
) -> gtsam.CustomFactor:
    """White-noise-acceleration factor ``r = [p1 - p0 - v0 dt ; v1 - v0]`` between two states.

    Keys: ``key_p0``, ``key_v0``, ``key_p1``, ``key_v1`` (``Point3``, ECEF m and m/s). ``dt_s`` the time from
    state 0 to state 1 [s]; ``q_enu_m2ps3`` (3,) acceleration spectral densities E, N, U [m^2/s^3];
    ``rot_enu_ecef`` the ECEF-to-ENU rotation at the reference position. Noise: :func:`wna_covariance`.
    """
    import gtsam

    noise = gtsam.noiseModel.Gaussian.Covariance(wna_covariance(dt_s, q_enu_m2ps3, rot_enu_ecef))
    eye = np.eye(3)
    zero = np.zeros((3, 3))
    j_p0 = np.vstack([-eye, zero])
    j_v0 = np.vstack([-dt_s * eye, -eye])
    j_p1 = np.vstack([eye, zero])
    j_v1 = np.vstack([zero, eye])
    dt = float(dt_s)

    def error(_this: object, v: gtsam.Values, h: list[FloatArray] | None) -> FloatArray:
        p0, v0 = v.atPoint3(key_p0), v.atPoint3(key_v0)
        p1, v1 = v.atPoint3(key_p1), v.atPoint3(key_v1)
        if h is not None:
            h[0], h[1], h[2], h[3] = j_p0, j_v0, j_p1, j_v1
        return np.concatenate([p1 - p0 - v0 * dt, v1 - v0])

    return gtsam.CustomFactor(noise, [key_p0, key_v0, key_p1, key_v1], error)


def clock_covariance(n_clocks: int, dt_s: float, q_bias_m2ps: float, q_drift_m2ps3: float) -> FloatArray:
    """(K + 1, K + 1) covariance of ``[b1_s - b0_s - d0 dt (K rows) ; d1 - d0]`` (see the module docstring)."""
    if not dt_s > 0.0:
        raise ConfigError(f"clock model needs a positive time step, got dt = {dt_s} s")
    if not (q_bias_m2ps > 0.0 and q_drift_m2ps3 > 0.0):
        raise ConfigError(
            f"clock process noises must be > 0, got q_bias = {q_bias_m2ps} m^2/s, q_drift = {q_drift_m2ps3} m^2/s^3"
        )
    k = int(n_clocks)
    cov = np.full((k + 1, k + 1), q_drift_m2ps3 * dt_s**3 / 3.0)
    cov[:k, :k] += q_bias_m2ps * dt_s * np.eye(k)
    cov[:k, k] = cov[k, :k] = q_drift_m2ps3 * dt_s**2 / 2.0
    cov[k, k] = q_drift_m2ps3 * dt_s
    return cov


def clock_factor(
    keys_b0: Sequence[int],
    key_d0: int,
    keys_b1: Sequence[int],
    key_d1: int,
    dt_s: float,
    q_bias_m2ps: float,
    q_drift_m2ps3: float,
) -> gtsam.CustomFactor:
    """Clock factor ``r = [b1_s - b0_s - d0 dt for each s ; d1 - d0]`` over K constellations' clocks.

    Keys: ``keys_b0``/``keys_b1`` the K clock biases (1-vectors, m) of states 0 and 1, in the same order;
    ``key_d0``/``key_d1`` the common clock drifts (1-vectors, m/s). K = 0 gives the drift random walk alone.
    Noise: :func:`clock_covariance`. A constellation whose clock jumped is simply left out.
    """
    import gtsam

    k = len(keys_b0)
    if len(keys_b1) != k:
        raise ConfigError(
            f"clock factor got {k} clocks at state 0 and {len(keys_b1)} at state 1; pass the same"
        )
    noise = gtsam.noiseModel.Gaussian.Covariance(clock_covariance(k, dt_s, q_bias_m2ps, q_drift_m2ps3))
    dt = float(dt_s)
    jacs: list[FloatArray] = []
    for s in range(k):  # d r / d b0_s
        j = np.zeros((k + 1, 1))
        j[s, 0] = -1.0
        jacs.append(j)
    j_d0 = np.zeros((k + 1, 1))
    j_d0[:k, 0] = -dt
    j_d0[k, 0] = -1.0
    jacs.append(j_d0)
    for s in range(k):  # d r / d b1_s
        j = np.zeros((k + 1, 1))
        j[s, 0] = 1.0
        jacs.append(j)
    j_d1 = np.zeros((k + 1, 1))
    j_d1[k, 0] = 1.0
    jacs.append(j_d1)
    keys = [*map(int, keys_b0), int(key_d0), *map(int, keys_b1), int(key_d1)]
    b0k, b1k = list(map(int, keys_b0)), list(map(int, keys_b1))

    def error(_this: object, v: gtsam.Values, h: list[FloatArray] | None) -> FloatArray:
        d0 = v.atVector(key_d0)[0]
        out = np.empty(k + 1)
        for s in range(k):
            out[s] = v.atVector(b1k[s])[0] - v.atVector(b0k[s])[0] - d0 * dt
        out[k] = v.atVector(key_d1)[0] - d0
        if h is not None:
            for a, j in enumerate(jacs):
                h[a] = j
        return out

    return gtsam.CustomFactor(noise, keys, error)
