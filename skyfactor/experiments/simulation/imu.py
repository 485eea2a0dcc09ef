"""The error model of a consumer MEMS IMU (Xsens MTi-10 class) for the simulator's ``/imu/data``.

The errors added to the ideal angular rate and specific force of each axis::

    e(t) = b_on + b_gm(t) + w(t) + vib(t)

- ``b_on``: turn-on bias, constant over a recording, drawn once per axis (sigma ``*_turn_on``);
- ``b_gm``: in-run bias, a first-order Gauss-Markov process of correlation time ``bias_tau_s`` whose standard
  deviation is the datasheet's in-run bias stability (the flat of the Allan deviation);
- ``w``: white noise of density ``*_noise_density`` (per-sample sigma ``density * sqrt(rate)``);
- ``vib``: vibration of a running car: an engine line (a sinusoid of ``vibration_hz``, random phase and a
  slow random amplitude) plus broad-band road roughness growing with speed; both average out over a GNSS epoch
  but enter every sample.

Defaults, Xsens MTi 10-series datasheet (MTi-10/20/30, document MT0503P, 2016; the MTi-10 IMU of the paper's
platform): gyro noise density 0.03 deg/s/sqrt(Hz), in-run bias stability 18 deg/h; accelerometer noise density
80 ug/sqrt(Hz), in-run bias stability 40 ug; bias repeatability (turn-on to turn-on, 1 year) 0.2 deg/s and
0.03 m/s^2. The vibration levels are typical of a passenger car body at a roof mount (0.1-0.3 m/s^2 RMS in
town), not a datasheet value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ...errors import ConfigError
from ...gnss.constants import OMEGA_E_RADPS

if TYPE_CHECKING:
    from .scene import ImuSettings
    from .trajectory import ImuSamples, Trajectory

__all__ = ["MTI10", "MemsErrors", "MemsImuModel", "mems_errors", "with_mems_errors"]

FloatArray = npt.NDArray[np.float64]

MICRO_G_MPS2 = 9.80665e-6
"""One micro-g [m/s^2]."""


@dataclass(frozen=True)
class MemsImuModel:
    """Error model of a MEMS IMU (see the module docstring); defaults: Xsens MTi-10 datasheet values."""

    gyro_noise_density_dps_rthz: float = 0.03
    """Gyro white-noise density [deg/s/sqrt(Hz)] (MTi-10: 0.03)."""
    gyro_bias_stability_dph: float = 18.0
    """Gyro in-run bias stability [deg/h] (MTi-10: 18)."""
    gyro_turn_on_dps: float = 0.2
    """Gyro turn-on bias sigma per axis [deg/s] (MTi-10 bias repeatability: 0.2)."""
    accel_noise_density_ug_rthz: float = 80.0
    """Accelerometer white-noise density [ug/sqrt(Hz)] (MTi-10: 80)."""
    accel_bias_stability_ug: float = 40.0
    """Accelerometer in-run bias stability [ug] (MTi-10: 40)."""
    accel_turn_on_mps2: float = 0.03
    """Accelerometer turn-on bias sigma per axis [m/s^2] (MTi-10 bias repeatability: 0.03)."""
    bias_tau_s: float = 100.0
    """Correlation time of the in-run bias (Gauss-Markov) [s]."""
    vibration_hz: float = 28.0
    """Engine vibration frequency [Hz] (about 1700 rpm of a four-cylinder engine)."""
    vibration_accel_mps2: float = 0.15
    """RMS of the engine vibration in the specific force [m/s^2] (each axis; half of it on x and y)."""
    vibration_gyro_dps: float = 0.1
    """RMS of the engine vibration in the angular rate [deg/s]."""
    road_accel_mps2_per_mps: float = 0.01
    """RMS of the road roughness in the specific force per m/s of speed [m/s^2 / (m/s)] (vertical; a third
    on x and y)."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"MEMS IMU setting {name} must be a finite number >= 0, got {value}")
        if not self.bias_tau_s > 0.0:
            raise ConfigError(f"MEMS IMU setting bias_tau_s must be > 0 s, got {self.bias_tau_s}")

    @property
    def gyro_noise_radps_rthz(self) -> float:
        """Gyro noise density [rad/s/sqrt(Hz)]."""
        return math.radians(self.gyro_noise_density_dps_rthz)

    @property
    def accel_noise_mps2_rthz(self) -> float:
        """Accelerometer noise density [m/s^2/sqrt(Hz)]."""
        return self.accel_noise_density_ug_rthz * MICRO_G_MPS2


MTI10 = MemsImuModel()
"""The Xsens MTi-10 class unit (datasheet values, see the module docstring)."""


@dataclass(frozen=True)
class MemsErrors:
    """The errors of N samples (structure of arrays), body axes."""

    gyro_radps: FloatArray
    """(N, 3) angular-rate error [rad/s] (all terms)."""
    accel_mps2: FloatArray
    """(N, 3) specific-force error [m/s^2] (all terms)."""
    gyro_bias_radps: FloatArray
    """(N, 3) the bias part (turn-on + in-run) of the gyro error [rad/s]."""
    accel_bias_mps2: FloatArray
    """(N, 3) the bias part of the accelerometer error [m/s^2]."""


def _gauss_markov(n: int, dt_s: float, tau_s: float, sigma: float, rng: np.random.Generator) -> FloatArray:
    """(n, 3) first-order Gauss-Markov processes of standard deviation ``sigma``, stationary from the start."""
    phi = math.exp(-dt_s / tau_s)
    q = sigma * math.sqrt(1.0 - phi * phi)
    w = rng.standard_normal((n, 3)) * q
    w[0] = rng.standard_normal(3) * sigma
    # x_k = phi x_{k-1} + w_k as a linear filter (exact, vectorised)
    from scipy.signal import lfilter

    return np.asarray(lfilter([1.0], [1.0, -phi], w, axis=0))


def mems_errors(
    t_s: npt.ArrayLike,
    speed_mps: npt.ArrayLike,
    model: MemsImuModel,
    rng: np.random.Generator,
) -> MemsErrors:
    """The errors of samples at the uniformly spaced times ``t_s`` (N,) [s] of a car at ``speed_mps`` (N,)."""
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(speed_mps, dtype=np.float64)
    n = t.shape[0]
    if v.shape != (n,):
        raise ConfigError(f"speed must have one value per IMU sample ({n}), got shape {v.shape}")
    dt = float(t[1] - t[0]) if n > 1 else 0.01
    rate = 1.0 / dt
    g_on = math.radians(model.gyro_turn_on_dps) * rng.standard_normal(3)
    a_on = model.accel_turn_on_mps2 * rng.standard_normal(3)
    g_gm = _gauss_markov(n, dt, model.bias_tau_s, math.radians(model.gyro_bias_stability_dph / 3600.0), rng)
    a_gm = _gauss_markov(n, dt, model.bias_tau_s, model.accel_bias_stability_ug * MICRO_G_MPS2, rng)
    g_w = model.gyro_noise_radps_rthz * math.sqrt(rate) * rng.standard_normal((n, 3))
    a_w = model.accel_noise_mps2_rthz * math.sqrt(rate) * rng.standard_normal((n, 3))
    # engine line: amplitude sqrt(2) RMS, slowly varying (Gauss-Markov, 5 s), random phase per axis
    phase = rng.uniform(0.0, 2.0 * math.pi, 3)
    line = np.sin(2.0 * math.pi * model.vibration_hz * t[:, None] + phase[None, :]) * math.sqrt(2.0)
    amp = 1.0 + 0.2 * _gauss_markov(n, dt, 5.0, 1.0, rng)
    axis_share = np.array([0.5, 0.5, 1.0])
    a_vib = model.vibration_accel_mps2 * axis_share * amp * line
    g_vib = math.radians(model.vibration_gyro_dps) * amp * line[:, ::-1]
    road = (
        model.road_accel_mps2_per_mps
        * v[:, None]
        * np.array([1 / 3, 1 / 3, 1.0])
        * rng.standard_normal((n, 3))
    )
    g_bias = g_on + g_gm
    a_bias = a_on + a_gm
    return MemsErrors(g_bias + g_w + g_vib, a_bias + a_w + a_vib + road, g_bias, a_bias)


def with_mems_errors(
    traj: Trajectory,
    settings: ImuSettings,
    lat_rad: float,
    rng: np.random.Generator,
    model: MemsImuModel = MTI10,
) -> ImuSamples:
    """The simulator's IMU samples with the MEMS errors of ``model`` instead of the simple noise of
    ``settings`` (the AHRS orientation is unchanged), and the Coriolis term a real accelerometer measures
    in the earth-fixed frame (``2 omega_ie x v``)."""
    from .trajectory import ImuSamples, simulate_imu

    ideal = replace(
        settings, gyro_bias_dps=0.0, gyro_noise_dps=0.0, accel_bias_mps2=0.0, accel_noise_mps2=0.0
    )
    base = simulate_imu(traj, ideal, lat_rad, rng)
    w_ie = OMEGA_E_RADPS * np.array([0.0, math.cos(lat_rad), math.sin(lat_rad)])
    cor = 2.0 * np.cross(w_ie, traj.v_enu_mps)
    s, c = np.sin(traj.heading_rad), np.cos(traj.heading_rad)
    cor_body = np.stack([cor[:, 0] * c - cor[:, 1] * s, cor[:, 0] * s + cor[:, 1] * c, cor[:, 2]], axis=1)
    speed = np.hypot(traj.v_enu_mps[:, 0], traj.v_enu_mps[:, 1])
    err = mems_errors(traj.t_s, speed, model, rng)
    return ImuSamples(
        base.t_s,
        base.gyro_radps + err.gyro_radps,
        base.accel_mps2 + cor_body + err.accel_mps2,
        base.quat_xyzw,
        base.heading_ahrs_rad,
        base.heading_bias_rad,
    )
