"""GNSS/INS sliding window: IMU preintegration between GNSS epochs, GNSS factors at the antenna of the pose.

Frame: a local ENU frame anchored at the antenna's WLS position of the epoch where the window (re)starts
(:class:`~skyfactor.factors.ins.LocalFrame`: a tangent plane, x east, y north, z up). State of epoch ``k``:

- ``x_k``: ``Pose3`` ``T_enu_imu``, the IMU frame (axes of the body: x right, y forward, z up; origin at the
  IMU) in the local frame;
- ``v_k``: velocity of the IMU in the local frame (``Vector3``, m/s);
- ``b_k``: ``imuBias.ConstantBias`` (accelerometer [m/s^2], gyro [rad/s]);
- one clock bias per constellation [m] and one common drift ``d_k`` [m/s], as in the GNSS-only window.

Factors::

    gtsam.CombinedImuFactor (PreintegratedCombinedMeasurements)   on (x, v, b)_{k-1}, (x, v, b)_k
    pseudorange at the antenna (LOS, or corrected NLOS with inflated noise)   on (x_k, clock_k)
    range rate from Doppler at the antenna                                     on (x_k, v_k, d_k)
    clock biases + drift random walks                                          on clocks and drifts
    AHRS heading of the body's forward axis (optional)                         on x_k

(:mod:`skyfactor.factors.ins`, :func:`skyfactor.factors.motion.clock_factor`). The antenna is at the lever arm
``InsSettings.lever_arm_m`` of the IMU (``[extrinsics] gnss_antenna_m - imu_m``). The preintegration uses
gravity ``g`` along -up (``InsSettings.gravity_mps2``, else the normal gravity of the first fix) and, when
``earth_rate``, the earth's rotation in the local frame as GTSAM's Coriolis term (a real gyro measures it).
IMU samples are integrated piecewise linearly between their stamps (each sub-interval takes the mean of its two
ends); a gap in the IMU stream is bridged by holding the samples at its ends, reported in the notes, and a gap
longer than ``max_bridge_s`` restarts the window. The states of the last ``lag_s`` seconds are kept by
``gtsam.IncrementalFixedLagSmoother``; older ones are marginalised.

Starting (first epoch, after a restart): the epoch needs a WLS fix and IMU data. Roll and pitch come from
levelling (the mean specific force over ``align_s`` before the epoch when the IMU is still; level otherwise),
heading from the AHRS when given, else from the Doppler velocity when faster than ``align_min_speed_mps``;
without a heading the epoch is reported not solved (``not aligned``) and the next one tries again.

Every input epoch gets a row: an epoch without usable pseudoranges (an outage) still gets a state carried by
the IMU alone, reported with its (growing) covariance, up to ``max_coast_s`` of outage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..factors.doppler import DopplerBlock, drift_key, range_rate_from_doppler_mps, velocity_key
from ..factors.ins import (
    InsDopplerBlock,
    InsPseudorangeBlock,
    LocalFrame,
    antenna_jacobian,
    bias_key,
    pose_heading_factor,
    pose_key,
)
from ..factors.motion import clock_factor
from ..factors.noise import NlosNoiseSettings
from ..factors.pseudorange import PseudorangeBlock, clock_key
from ..gnss.epoch import MeasurementTable
from ..gnss.frames import ecef_to_llh
from ..gnss.weighting import Cn0ElevationWeighting
from .assemble import sequential_solution
from .graph import DEFAULT_KERNEL_PARAM, RobustKernel, m_estimator
from .inputs import estimator_records, last_solved_index
from .integrity import RCOND_MIN, normal_rcond
from .nlos import UncorrectedNlos, corrected_nlos
from .records import evaluate_records
from .solution import EpochStatus, Estimator, Solution
from .window import HeadingInput, PerceptionInput, check_window_inputs
from .wls import WlsSettings, solve_wls

__all__ = [
    "ImuData",
    "ImuNoiseSettings",
    "InsResult",
    "InsSettings",
    "imu_intervals",
    "level_attitude",
    "normal_gravity_mps2",
    "run_ins",
    "solve_ins",
]

FloatArray = npt.NDArray[np.float64]

SECONDS_PER_WEEK = 604800.0
_CLOCK_SYMBOLS = ("g", "c", "e", "r", "j", "s", "i")
"""The symbols of :func:`skyfactor.factors.pseudorange.clock_key`."""
OMEGA_EARTH_RADPS = 7.2921151467e-5
"""WGS-84 earth rotation rate [rad/s]."""


def normal_gravity_mps2(lat_rad: float, h_m: float = 0.0) -> float:
    """WGS-84 normal gravity [m/s^2] (Somigliana, with the free-air term ``-3.086e-6 h``).

    ``g = 9.7803253359 (1 + 0.00193185265241 sin^2 lat) / sqrt(1 - 0.00669437999013 sin^2 lat) - 3.086e-6 h``
    """
    s2 = math.sin(lat_rad) ** 2
    return (
        9.7803253359 * (1.0 + 0.00193185265241 * s2) / math.sqrt(1.0 - 0.00669437999013 * s2) - 3.086e-6 * h_m
    )


@dataclass(frozen=True)
class ImuData:
    """N IMU samples (structure of arrays), in the IMU frame (axes of the body: x right, y forward, z up)."""

    t_s: FloatArray
    """(N,) GPS time of each sample, seconds since the GPS epoch (``week * 604800 + tow``), increasing [s]."""
    gyro_radps: FloatArray
    """(N, 3) angular rate [rad/s]."""
    accel_mps2: FloatArray
    """(N, 3) specific force [m/s^2] (reads +g on the up axis at rest)."""

    def __post_init__(self) -> None:
        n = self.t_s.shape[0] if self.t_s.ndim == 1 else -1
        if n < 0 or self.gyro_radps.shape != (n, 3) or self.accel_mps2.shape != (n, 3):
            raise ConfigError(
                f"IMU data must be t (N,), gyro (N, 3), accel (N, 3); got {self.t_s.shape}, "
                f"{self.gyro_radps.shape}, {self.accel_mps2.shape}"
            )
        bad = ~(
            np.isfinite(self.t_s) & np.isfinite(self.gyro_radps).all(1) & np.isfinite(self.accel_mps2).all(1)
        )
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise ConfigError(
                f"IMU sample {k} (t = {float(self.t_s[k])!r} s) is not finite; drop such samples first"
            )
        if n > 1 and np.any(np.diff(self.t_s) <= 0.0):
            k = int(np.flatnonzero(np.diff(self.t_s) <= 0.0)[0]) + 1
            raise ConfigError(
                f"IMU sample {k} (t = {float(self.t_s[k])!r} s) is not after the one before it; sort the samples and "
                "drop duplicates first"
            )

    @property
    def n(self) -> int:
        """Number of samples N."""
        return int(self.t_s.shape[0])


@dataclass(frozen=True)
class ImuNoiseSettings:
    """IMU noise of the preintegration (continuous-time densities) and the priors of the turn-on bias.

    Defaults: an Xsens MTi-10-class MEMS unit (MTi 10-series datasheet: gyro noise density 0.03 deg/s/sqrt(Hz),
    in-run bias stability 18 deg/h; accelerometer noise density 80 ug/sqrt(Hz), in-run bias stability 40 ug),
    with the bias random walks set so that the in-run stability is reached in about 100 s, and margins for
    vibration and temperature.
    """

    gyro_noise_radps_rthz: float = math.radians(0.03)
    """Gyro white noise density [rad/s/sqrt(Hz)]."""
    accel_noise_mps2_rthz: float = 80e-6 * 9.80665
    """Accelerometer white noise density [m/s^2/sqrt(Hz)]."""
    gyro_bias_rw_radps_rts: float = 2e-5
    """Gyro bias random walk [rad/s/sqrt(s)]."""
    accel_bias_rw_mps2_rts: float = 2e-4
    """Accelerometer bias random walk [m/s^2/sqrt(s)]."""
    integration_sigma_m: float = 1e-4
    """Integration (position from velocity) noise density of the preintegration [m/sqrt(s)]."""
    gyro_bias_sigma_radps: float = math.radians(0.5)
    """Prior sigma of the gyro turn-on bias [rad/s]."""
    accel_bias_sigma_mps2: float = 0.1
    """Prior sigma of the accelerometer turn-on bias [m/s^2]."""

    def __post_init__(self) -> None:
        for name in ("gyro_noise_radps_rthz", "accel_noise_mps2_rthz", "gyro_bias_rw_radps_rts",
                     "accel_bias_rw_mps2_rts", "integration_sigma_m", "gyro_bias_sigma_radps",
                     "accel_bias_sigma_mps2"):  # fmt: skip
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ConfigError(f"IMU noise setting {name} must be > 0, got {value}")


@dataclass(frozen=True)
class InsSettings:
    """Settings of the GNSS/INS window."""

    wls: WlsSettings = field(default_factory=lambda: WlsSettings(weighting=Cn0ElevationWeighting()))
    """Measurement model shared with WLS (systems, masks, weighting, atmosphere) and the starting WLS."""
    imu: ImuNoiseSettings = field(default_factory=ImuNoiseSettings)
    """IMU noise and bias priors."""
    lag_s: float = 5.0
    """Smoother lag: states older than ``t_newest - lag_s`` are marginalised [s]."""
    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The GNSS antenna in the IMU frame [m] (``gnss_antenna_m - imu_m`` of ``[extrinsics]``)."""
    gravity_mps2: float | None = None
    """Gravity magnitude [m/s^2]; None: WGS-84 normal gravity at the first fix (:func:`normal_gravity_mps2`)."""
    earth_rate: bool = True
    """Compensate the earth's rotation (GTSAM's Coriolis term with the earth rate in the local frame)."""
    imu_time_offset_s: float = 0.0
    """Added to every IMU stamp before it is matched to the GNSS epochs [s]."""
    kernel: RobustKernel = RobustKernel.NONE
    """Robust kernel on every pseudorange factor. Default none (Gaussian): in street canyons most residuals
    are NLOS biases, not rare outliers, and a redescending kernel started from a biased WLS fix keeps the
    wrong satellites (development seed 101 of canyon-regular: Cauchy 27.8 m, Huber 19.2 m, none 13.6 m mean
    2D); the IMU carries the trajectory through the measurements it would have rejected."""
    kernel_param: float | None = None
    """Pseudorange kernel parameter (None: the graph estimator's default)."""
    doppler: bool = True
    """Use Doppler (range-rate) factors."""
    doppler_sigma_mps: float = 0.3
    """Standard deviation of a range rate from Doppler [m/s]."""
    doppler_kernel: RobustKernel = RobustKernel.HUBER
    """Robust kernel on every Doppler factor."""
    q_clock_m2ps: float = 1.0
    """Random walk of each clock bias beyond the drift [m^2/s]."""
    q_drift_m2ps3: float = 1.0
    """Random walk of the clock drift [m^2/s^3]."""
    clock_jump_m: float = 1000.0
    """A constellation's clock restarts free when its measured clock is off the prediction by more [m]."""
    heading: bool = True
    """Use the AHRS heading (when given) as a factor on the pose's forward axis."""
    max_bridge_s: float = 2.0
    """An IMU gap longer than this inside an interval restarts the window [s] (shorter ones are bridged)."""
    report_gap_s: float = 0.05
    """IMU gaps longer than this are reported in the notes [s]."""
    max_coast_s: float = 60.0
    """Epochs more than this after the last epoch with pseudoranges are not reported (IMU-only drift) [s]."""
    align_s: float = 1.0
    """Levelling window before the starting epoch [s]."""
    static_gyro_radps: float = math.radians(1.0)
    """The IMU is still (levelling applies) when every gyro axis stays within this of its mean [rad/s]."""
    static_accel_mps2: float = 0.2
    """... and the specific force stays within this of its mean, and its norm within this of ``g`` [m/s^2]."""
    align_min_speed_mps: float = 2.0
    """Without an AHRS heading, the heading comes from the Doppler velocity above this speed [m/s]."""
    prior_position_sigma_m: float = 30.0
    """Sigma of the starting position prior, at the WLS fix [m]."""
    prior_tilt_sigma_rad: float = math.radians(2.0)
    """Sigma of the starting roll and pitch [rad] (levelled; 3x when not still)."""
    prior_yaw_sigma_rad: float = math.radians(5.0)
    """Sigma of the starting heading [rad] (at least the AHRS sigma)."""
    prior_velocity_sigma_mps: float = 1.0
    """Sigma of the starting velocity (0.05 m/s when still) [m/s]."""
    prior_clock_sigma_m: float = 1e4
    """Sigma of a clock bias that starts free [m]."""
    prior_drift_sigma_mps: float = 1e3
    """Sigma of the first clock drift [m/s]."""
    relinearize_threshold: float = 0.05
    """iSAM2 relinearisation threshold scale: a pose relinearises beyond 0.2x this in rotation [rad] or 10x in
    translation [m], a velocity beyond 2x [m/s], a bias beyond 0.4x [m/s^2] / 0.02x [rad/s]; clocks enter
    linearly and never relinearise."""

    def __post_init__(self) -> None:
        for name in ("lag_s", "doppler_sigma_mps", "q_clock_m2ps", "q_drift_m2ps3", "clock_jump_m",
                     "max_bridge_s", "report_gap_s", "max_coast_s", "align_s", "static_gyro_radps",
                     "static_accel_mps2", "align_min_speed_mps", "prior_position_sigma_m",
                     "prior_tilt_sigma_rad", "prior_yaw_sigma_rad", "prior_velocity_sigma_mps",
                     "prior_clock_sigma_m", "prior_drift_sigma_mps", "relinearize_threshold"):  # fmt: skip
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ConfigError(f"ins setting {name} must be > 0, got {value}")
        if self.gravity_mps2 is not None and not 9.7 <= self.gravity_mps2 <= 9.9:
            raise ConfigError(
                f"ins setting gravity_mps2 must be in 9.7 .. 9.9 m/s^2, got {self.gravity_mps2}"
            )
        if len(self.lever_arm_m) != 3 or not all(
            math.isfinite(x) and abs(x) <= 20.0 for x in self.lever_arm_m
        ):
            raise ConfigError(
                f"ins setting lever_arm_m must be 3 finite numbers within 20 m, got {self.lever_arm_m}"
            )
        if not math.isfinite(self.imu_time_offset_s) or abs(self.imu_time_offset_s) > 10.0:
            raise ConfigError(
                f"ins setting imu_time_offset_s must be within 10 s, got {self.imu_time_offset_s}"
            )
        for name in ("kernel", "doppler_kernel"):
            if not isinstance(getattr(self, name), RobustKernel):
                raise ConfigError(f"ins setting {name} must be a RobustKernel, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class InsResult:
    """What :func:`run_ins` produced: the solution (antenna positions) and the INS states."""

    solution: Solution
    """Per-epoch antenna positions, clocks, covariances and statuses (method ``ins``)."""
    frame: LocalFrame | None
    """The local frame of the last window (None when it never started)."""
    v_ecef_mps: FloatArray
    """(E, 3) antenna velocity, ECEF [m/s] (NaN where not solved)."""
    heading_rad: FloatArray
    """(E,) heading of the body's forward axis, clockwise from north [rad]."""
    accel_bias_mps2: FloatArray
    """(E, 3) accelerometer bias estimate [m/s^2]."""
    gyro_bias_radps: FloatArray
    """(E, 3) gyro bias estimate [rad/s]."""
    imu_only: npt.NDArray[np.bool_]
    """(E,) the epoch had no pseudorange: carried by the IMU alone."""
    notes: tuple[str, ...]
    """IMU gaps bridged, restarts and why."""


def imu_intervals(imu: ImuData, ta_s: float, tb_s: float) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """The IMU signal over ``[ta_s, tb_s]`` as piecewise-constant sub-intervals for the preintegration.

    The samples are joined linearly (held constant beyond the first / last); each sub-interval between
    consecutive stamps (clipped to the interval) takes the signal at its middle, i.e. the mean of its two ends.
    Returns ``(accel (K, 3), gyro (K, 3), dt (K,), longest gap [s])``; the longest gap counts the time from
    ``ta_s`` to the first sample and from the last sample to ``tb_s`` (inf when no sample is in reach).
    """
    t = imu.t_s
    if imu.n == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), math.inf
    j0 = max(int(np.searchsorted(t, ta_s, "right")) - 1, 0)  # last sample at or before ta (or the first)
    j1 = min(int(np.searchsorted(t, tb_s, "left")), imu.n - 1)  # first sample at or after tb (or the last)
    near = t[j0 : j1 + 1]
    spans = [float(np.max(np.diff(near)))] if near.size > 1 else []
    spans += [float(near[0] - ta_s), float(tb_s - near[-1])]
    gap = max(spans)
    knots = np.concatenate([[ta_s], near[(near > ta_s) & (near < tb_s)], [tb_s]])
    dt = np.diff(knots)
    keep = dt > 0.0
    mid = 0.5 * (knots[:-1] + knots[1:])[keep]
    acc = np.stack([np.interp(mid, t, imu.accel_mps2[:, k]) for k in range(3)], axis=1)
    gyr = np.stack([np.interp(mid, t, imu.gyro_radps[:, k]) for k in range(3)], axis=1)
    return acc, gyr, dt[keep], gap


def level_attitude(f_body: FloatArray, heading_rad: float) -> FloatArray:
    """(3, 3) ``R_enu_imu`` whose up axis is along the specific force ``f_body`` (3,) and whose forward axis
    (body y) points at ``heading_rad`` (clockwise from north)."""
    f = np.asarray(f_body, dtype=np.float64) / float(np.linalg.norm(f_body))
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(f, z)
    s, c = float(np.linalg.norm(axis)), float(f @ z)
    if s < 1e-12:
        tilt = np.eye(3)
    else:
        k = axis / s
        kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        ang = math.atan2(s, c)
        tilt = np.eye(3) + math.sin(ang) * kx + (1.0 - math.cos(ang)) * (kx @ kx)
    fwd = tilt[:, 1]
    yaw = math.atan2(fwd[0], fwd[1]) - heading_rad  # counter-clockwise rotation about up
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return np.asarray(rz @ tilt)


def _pim_params(settings: InsSettings, gravity_mps2: float, lat_rad: float) -> Any:
    import gtsam

    n = settings.imu
    p = gtsam.PreintegrationCombinedParams.MakeSharedU(gravity_mps2)
    eye = np.eye(3)
    p.setGyroscopeCovariance(n.gyro_noise_radps_rthz**2 * eye)
    p.setAccelerometerCovariance(n.accel_noise_mps2_rthz**2 * eye)
    p.setIntegrationCovariance(n.integration_sigma_m**2 * eye)
    p.setBiasOmegaCovariance(n.gyro_bias_rw_radps_rts**2 * eye)
    p.setBiasAccCovariance(n.accel_bias_rw_mps2_rts**2 * eye)
    if settings.earth_rate:
        p.setOmegaCoriolis(OMEGA_EARTH_RADPS * np.array([0.0, math.cos(lat_rad), math.sin(lat_rad)]))
    return p


def _noise(sigmas: FloatArray, m_est: Any) -> list[Any]:
    import gtsam

    iso = gtsam.noiseModel.Isotropic.Sigma
    if m_est is None:
        return [iso(1, s) for s in sigmas.tolist()]
    rob = gtsam.noiseModel.Robust.Create
    return [rob(m_est, iso(1, s)) for s in sigmas.tolist()]


def _kernel(kind: RobustKernel, param: float | None) -> Any:
    if kind is RobustKernel.NONE:
        return None
    return m_estimator(kind, param if param is not None else DEFAULT_KERNEL_PARAM[kind])


def solve_ins(
    table: MeasurementTable,
    iono_gps: FloatArray | None,
    imu: ImuData,
    settings: InsSettings = InsSettings(),
    *,
    iono_bds: FloatArray | None = None,
    heading: HeadingInput | None = None,
    perception: PerceptionInput | None = None,
) -> Solution:
    """GNSS/INS solutions of every epoch of ``table`` (see the module docstring); :func:`run_ins`'s solution."""
    return run_ins(
        table, iono_gps, imu, settings, iono_bds=iono_bds, heading=heading, perception=perception
    ).solution


def run_ins(
    table: MeasurementTable,
    iono_gps: FloatArray | None,
    imu: ImuData,
    settings: InsSettings = InsSettings(),
    *,
    iono_bds: FloatArray | None = None,
    heading: HeadingInput | None = None,
    perception: PerceptionInput | None = None,
) -> InsResult:
    """The GNSS/INS window over ``table`` with the IMU samples ``imu`` (module docstring).

    ``heading`` optional AHRS heading per epoch (used as a factor when ``settings.heading``, and to align);
    ``perception`` optional visibility and NLOS delays per record (corrected NLOS with the inflated noise of
    :func:`skyfactor.estimation.nlos.corrected_nlos`, NLOS without a delay left out), as ``window`` uses them.
    """
    import gtsam

    ws = settings.wls
    systems = tuple(ws.systems)
    k_sys = len(systems)
    n_ep = table.n_epochs
    m = table.sat.shape[0]
    ep = table.epoch_index
    check_window_inputs(n_ep, m, heading, perception)
    if settings.imu_time_offset_s != 0.0:
        imu = ImuData(imu.t_s + settings.imu_time_offset_s, imu.gyro_radps, imu.accel_mps2)

    # --- Start points and per-record frozen quantities (as the GNSS-only window). ---
    wls = solve_wls(table, iono_gps, ws, iono_bds=iono_bds, estimator=Estimator.WLS)
    wls_reason = np.full(m, "", dtype="<U96") if wls.record_reason is None else wls.record_reason
    inputs = estimator_records(table, ws, wls_reason != "")
    sys_col, usable = inputs.sys_col, inputs.usable
    record_reason = np.where(wls_reason != "", wls_reason, inputs.screen_reason)
    last_ok = last_solved_index(wls.ok)
    has_eval = last_ok >= 0
    p_eval = np.zeros((n_ep, 3))
    p_eval[has_eval] = wls.p_ecef_m[last_ok[has_eval]]
    base_ok = usable & has_eval[ep]
    pr, p_sv, dts = inputs.pr_m, inputs.p_sv_ecef_m, inputs.dt_sv_s
    el = np.full(m, np.nan)
    az = np.full(m, np.nan)
    delay = np.zeros(m)
    var = np.full(m, np.nan)
    rec = np.flatnonzero(base_ok)
    if rec.size:
        llh_ep = np.zeros((n_ep, 3))
        llh_ep[has_eval] = ecef_to_llh(p_eval[has_eval])
        ev = evaluate_records(
            p_eval[ep[rec]], p_sv[rec], table.tow_s[ep[rec]], table.system[rec], table.freq_hz[rec],
            table.cn0_dbhz[rec], inputs.var_eph_m2[rec], iono_gps=iono_gps, iono_bds=iono_bds,
            atmosphere=ws.atmosphere, weighting=ws.weighting, llh_rx=llh_ep[ep[rec]],
        )  # fmt: skip
        el[rec], az[rec], delay[rec], var[rec] = ev.el_rad, ev.az_rad, ev.atmos_delay_m, ev.var_m2
    use = base_ok & (np.nan_to_num(el, nan=-1.0) >= ws.elev_mask_rad)
    if perception is not None:
        corr = corrected_nlos(
            perception.cls, perception.confidence, perception.reflection_delay_m, perception.delay_spread_m,
            var, uncorrected=UncorrectedNlos.EXCLUDE, noise=NlosNoiseSettings(), considered=use,
        )  # fmt: skip
        use &= ~corr.exclude
        pr = pr - corr.pr_offset_m
        var = corr.var_m2
    sigma = np.sqrt(np.where(use, var, 1.0))
    rr_mps = range_rate_from_doppler_mps(table.dop_hz, table.freq_hz)
    dop_ok = (
        use
        & np.isfinite(rr_mps)
        & np.all(np.isfinite(table.v_sv_ecef_mps), axis=1)
        & np.isfinite(table.ddt_sv_sps)
        & settings.doppler
    )
    v_sv, ddts = inputs.v_sv_ecef_mps, inputs.ddt_sv_sps
    pr_kernel = _kernel(settings.kernel, settings.kernel_param)
    dop_kernel = _kernel(settings.doppler_kernel, None)
    t_abs = table.week.astype(np.float64) * SECONDS_PER_WEEK + table.tow_s
    v_dop = _doppler_velocity(table, wls, ws, use)

    # --- Outputs. ---
    status = np.full(n_ep, EpochStatus.NO_MEASUREMENTS.value, dtype="<U16")
    reason = np.full(n_ep, "no usable measurement", dtype="<U64")
    p_out = np.full((n_ep, 3), np.nan)
    v_out = np.full((n_ep, 3), np.nan)
    hd_out = np.full(n_ep, np.nan)
    ba_out = np.full((n_ep, 3), np.nan)
    bg_out = np.full((n_ep, 3), np.nan)
    clk_out = np.full((n_ep, k_sys), np.nan)
    cov_out = np.full((n_ep, 3, 3), np.nan)
    n_sats = np.zeros(n_ep, dtype=np.int64)
    chi2 = np.full(n_ep, np.nan)
    used = np.zeros(m, dtype=bool)
    res_out = np.full(m, np.nan)
    present_out = np.zeros((n_ep, k_sys), dtype=bool)
    imu_only = np.zeros(n_ep, dtype=bool)
    notes: list[str] = []

    lever = np.asarray(settings.lever_arm_m, dtype=np.float64)
    n_bias = settings.imu
    bias_prior = gtsam.noiseModel.Diagonal.Sigmas(
        np.r_[np.full(3, n_bias.accel_bias_sigma_mps2), np.full(3, n_bias.gyro_bias_sigma_radps)]
    )
    iso = gtsam.noiseModel.Isotropic.Sigma
    smoother: Any = None
    frame: LocalFrame | None = None
    params: Any = None
    last_i = -1
    last_t = -math.inf
    last_gnss_t = -math.inf
    last_pose: Any = None
    last_v = np.zeros(3)
    last_bias: Any = None
    last_d = 0.0
    last_clk: dict[int, float] = {}
    clk_keys_of: dict[int, dict[int, int]] = {}
    t0 = 0.0

    for i in range(n_ep):
        a, b = int(table.epoch_start[i]), int(table.epoch_start[i + 1])
        rows = a + np.flatnonzero(use[a:b])
        ti = float(t_abs[i])
        restart = smoother is None
        pim: Any = None
        if not restart:
            dt = ti - last_t
            if dt <= 0.0:
                status[i] = EpochStatus.NO_MEASUREMENTS.value
                reason[i] = "epoch not after the one before it"
                continue
            acc, gyr, dts_k, gap = imu_intervals(imu, last_t, ti)
            if gap > settings.max_bridge_s:
                notes.append(f"IMU gap of {gap:.2f} s before t = {ti:.3f} s (epoch {i}): window restarted")
                restart = True
            else:
                if gap > settings.report_gap_s:
                    notes.append(f"IMU gap of {gap:.3f} s before t = {ti:.3f} s (epoch {i}) bridged")
                pim = gtsam.PreintegratedCombinedMeasurements(params, last_bias)
                for k in range(dts_k.shape[0]):
                    pim.integrateMeasurement(acc[k], gyr[k], float(dts_k[k]))
        if restart:
            smoother = None
            if rows.size == 0:
                continue
            why = _start_problem(wls.ok[i], imu, ti, settings)
            if not why:
                init = _align(imu, ti, i, heading, v_dop, settings, wls.p_ecef_m[i], lever)
                if isinstance(init, str):
                    why = init
            if why:
                status[i] = wls.status[i] if not wls.ok[i] else EpochStatus.NO_MEASUREMENTS.value
                reason[i] = f"ins not started: {why}"[:64]
                continue
            assert not isinstance(init, str)
            frame, pose0, v0, sig_pose, sig_v = init
            llh0 = ecef_to_llh(frame.origin_ecef_m)
            g = settings.gravity_mps2 or normal_gravity_mps2(float(llh0[0]), float(llh0[2]))
            params = _pim_params(settings, g, float(llh0[0]))
            smoother = _make_smoother(settings)
            clk_keys_of = {}
            t0 = ti
            last_bias = gtsam.imuBias.ConstantBias()
        elif ti - last_gnss_t > settings.max_coast_s and rows.size == 0:
            status[i] = EpochStatus.NO_MEASUREMENTS.value
            reason[i] = f"no GNSS for {ti - last_gnss_t:.0f} s (> max_coast_s); IMU only"[:64]
            # keep propagating so that the window resumes when GNSS returns
        assert frame is not None
        xk, vk, bk, dk = pose_key(i), velocity_key(i), bias_key(i), drift_key(i)
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        stamps = gtsam.FixedLagSmootherKeyTimestampMap()
        if restart:
            pose_pred, v_pred, d_pred = pose0, v0, 0.0
            prev_clk: dict[int, float] = {}
            graph.add(gtsam.PriorFactorPose3(xk, pose_pred, gtsam.noiseModel.Diagonal.Sigmas(sig_pose)))
            graph.add(gtsam.PriorFactorVector(vk, v_pred, gtsam.noiseModel.Diagonal.Sigmas(sig_v)))
            graph.add(gtsam.PriorFactorConstantBias(bk, last_bias, bias_prior))
            graph.add(gtsam.PriorFactorVector(dk, np.array([0.0]), iso(1, settings.prior_drift_sigma_mps)))
        else:
            nav = pim.predict(gtsam.NavState(last_pose, last_v), last_bias)
            pose_pred, v_pred, d_pred = nav.pose(), np.asarray(nav.velocity()), last_d
            prev_clk = {j: c + last_d * (ti - last_t) for j, c in last_clk.items()}
            graph.add(
                gtsam.CombinedImuFactor(
                    pose_key(last_i), velocity_key(last_i), xk, vk, bias_key(last_i), bk, pim
                )
            )
        t_rel = ti - t0
        pm = pose_pred.matrix()
        cols = sys_col[rows]
        block = PseudorangeBlock(pr[rows], p_sv[rows], dts[rows], delay[rows])
        pblock = InsPseudorangeBlock(block, frame, lever)
        clk_now: dict[int, float] = dict(prev_clk)
        free: set[int] = set()
        if rows.size:
            r0, _ = pblock.at(pm)
            for j in np.unique(cols).tolist():
                b_meas = float(np.median(r0[cols == j]))
                if j in prev_clk and abs(b_meas - prev_clk[j]) <= settings.clock_jump_m:
                    continue
                free.add(j)
                clk_now[j] = b_meas
        keys_now = {j: clock_key(systems[j], i) for j in clk_now}
        chained = [j for j in clk_now if j not in free]
        for j, val in clk_now.items():
            values.insert(keys_now[j], np.array([val]))
            stamps.insert((keys_now[j], t_rel))
            if j in free:
                graph.add(
                    gtsam.PriorFactorVector(
                        keys_now[j], np.array([val]), iso(1, settings.prior_clock_sigma_m)
                    )
                )
        values.insert(xk, pose_pred)
        values.insert(vk, v_pred)
        values.insert(bk, last_bias)
        values.insert(dk, np.array([d_pred]))
        for key in (xk, vk, bk, dk):
            stamps.insert((key, t_rel))
        if rows.size:
            for f in pblock.factors(xk, [keys_now[c] for c in cols.tolist()], _noise(sigma[rows], pr_kernel)):
                graph.add(f)
            drows = rows[dop_ok[rows]]
            if drows.size:
                omega = _gyro_at(imu, ti) - np.asarray(last_bias.gyroscope())
                dblock = InsDopplerBlock(DopplerBlock(rr_mps[drows], p_sv[drows], v_sv[drows], ddts[drows]),
                                         frame, lever, omega)  # fmt: skip
                for f in dblock.factors(
                    xk, vk, dk, _noise(np.full(drows.size, settings.doppler_sigma_mps), dop_kernel)
                ):
                    graph.add(f)
        if not restart:
            prev_keys = clk_keys_of[last_i]
            graph.add(clock_factor([prev_keys[j] for j in chained], drift_key(last_i), [keys_now[j] for j in chained],
                                   dk, ti - last_t, settings.q_clock_m2ps, settings.q_drift_m2ps3))  # fmt: skip
        if settings.heading and heading is not None and np.isfinite(heading.heading_rad[i]):
            graph.add(pose_heading_factor(xk, float(heading.heading_rad[i]), float(heading.sigma_rad[i])))
        try:
            smoother.update(graph, values, stamps)
            est = smoother.calculateEstimate()
            pose_new = est.atPose3(xk)
            v_new = np.asarray(est.atVector(vk))
            bias_new = est.atConstantBias(bk)
            d_new = float(est.atVector(dk)[0])
            clk_new = {j: float(est.atVector(kk)[0]) for j, kk in keys_now.items()}
            cov6 = np.asarray(smoother.marginalCovariance(xk))
        except RuntimeError as exc:
            status[i] = EpochStatus.SINGULAR.value
            reason[i] = f"smoother update failed ({str(exc).splitlines()[0][:40]}); restarting"[:64]
            smoother = None
            continue
        rot = pose_new.rotation().matrix()
        jac = antenna_jacobian(rot, lever, frame.rot_ecef_enu)
        cov = jac @ cov6 @ jac.T
        p_ant = pblock.antenna_ecef_m(pose_new.matrix())
        cov_rcond = float(normal_rcond(cov))
        if not (cov_rcond >= RCOND_MIN and np.all(np.isfinite(p_ant)) and np.all(np.isfinite(v_new))):
            status[i] = EpochStatus.SINGULAR.value
            reason[i] = f"ins state not determined (rcond {cov_rcond:.1e}); restarting"
            smoother = None
            continue
        clk_keys_of = {i: keys_now}
        last_i, last_t = i, ti
        last_pose, last_v, last_bias, last_d, last_clk = pose_new, v_new, bias_new, d_new, clk_new
        if rows.size:
            last_gnss_t = ti
        elif ti - last_gnss_t > settings.max_coast_s:
            continue
        status[i] = EpochStatus.OK.value
        reason[i] = ""
        p_out[i] = p_ant
        omega = _gyro_at(imu, ti) - np.asarray(bias_new.gyroscope())
        v_out[i] = frame.rot_ecef_enu @ (v_new + rot @ np.cross(omega, lever))
        fwd = rot[:, 1]
        hd_out[i] = math.atan2(fwd[0], fwd[1]) % (2.0 * math.pi)
        ba_out[i] = np.asarray(bias_new.accelerometer())
        bg_out[i] = np.asarray(bias_new.gyroscope())
        for j, c in clk_new.items():
            clk_out[i, j] = c
        cov_out[i] = cov
        n_sats[i] = rows.size
        imu_only[i] = rows.size == 0
        if rows.size:
            present_out[i, np.unique(cols)] = True
            res = pblock.residual_m(pose_new.matrix(), np.array([clk_new[c] for c in cols.tolist()]))
            used[rows] = True
            res_out[rows] = res
            chi2[i] = float(np.sum(res * res / var[rows]))

    sol = sequential_solution(
        Estimator.INS, systems, table, status=status, reason=reason, p_ecef_m=p_out, clock_m=clk_out,
        cov_ecef_m2=cov_out, n_sats=n_sats, present=present_out, chi2=chi2,
        n_iter=(status == EpochStatus.OK.value).astype(np.int64),
        residual_m=res_out, used=used, el_rad=el, az_rad=az, var_m2=var, use=use, record_reason=record_reason,
    )  # fmt: skip
    ok = sol.ok
    return InsResult(
        solution=sol,
        frame=frame,
        v_ecef_mps=np.where(ok[:, None], v_out, np.nan),
        heading_rad=np.where(ok, hd_out, np.nan),
        accel_bias_mps2=np.where(ok[:, None], ba_out, np.nan),
        gyro_bias_radps=np.where(ok[:, None], bg_out, np.nan),
        imu_only=imu_only & ok,
        notes=tuple(notes),
    )


def _make_smoother(settings: InsSettings) -> Any:
    import gtsam

    params = gtsam.ISAM2Params()
    # Per-variable-type thresholds: the GNSS factors are nearly linear in position (ranges of 2e7 m), the IMU
    # factor is not in rotation; relinearising every state for centimetres would cost most of the time.
    th = settings.relinearize_threshold
    thresholds = gtsam.ISAM2ThresholdMap()
    thresholds.insert(("x", np.array([th * 0.2] * 3 + [th * 100.0] * 3)))  # rad, m
    thresholds.insert(("v", np.full(3, th * 10.0)))  # m/s
    thresholds.insert(("b", np.array([th * 0.4] * 3 + [th * 0.02] * 3)))  # m/s^2, rad/s
    thresholds.insert(("d", np.array([th * 1e6])))  # m/s: linear everywhere
    for sym in _CLOCK_SYMBOLS:
        thresholds.insert((sym, np.array([th * 1e6])))  # m: linear everywhere
    params.setRelinearizeThreshold(thresholds)
    params.relinearizeSkip = 1
    params.findUnusedFactorSlots = True
    params.setFactorization("QR")  # the bias random walks make Cholesky report indeterminate systems
    return gtsam.IncrementalFixedLagSmoother(settings.lag_s, params)


def _gyro_at(imu: ImuData, t_s: float) -> FloatArray:
    return np.array([float(np.interp(t_s, imu.t_s, imu.gyro_radps[:, k])) for k in range(3)])


def _start_problem(wls_ok: bool, imu: ImuData, t_s: float, settings: InsSettings) -> str:
    """Why the window cannot start at ``t_s`` ('' when it can)."""
    if not wls_ok:
        return "no WLS fix to start from"
    if imu.n == 0:
        return "no IMU samples"
    k = int(np.searchsorted(imu.t_s, t_s))
    near = min(abs(imu.t_s[min(k, imu.n - 1)] - t_s), abs(imu.t_s[max(k - 1, 0)] - t_s))
    if near > settings.max_bridge_s:
        return f"no IMU sample within {settings.max_bridge_s:g} s"
    return ""


def _doppler_velocity(
    table: MeasurementTable, wls: Solution, ws: WlsSettings, use: npt.NDArray[np.bool_]
) -> Any:
    from .velocity import VelocitySettings, solve_doppler_velocity

    if not np.any(np.isfinite(table.dop_hz)):
        return None
    vs = VelocitySettings(systems=tuple(ws.systems), elev_mask_rad=ws.elev_mask_rad, vertical_sigma_mps=0.2,
                          min_records=3)  # fmt: skip
    p = np.where(wls.ok[:, None], wls.p_ecef_m, np.nan)
    return solve_doppler_velocity(table, p, vs, use=use)


def _align(
    imu: ImuData,
    t_s: float,
    i: int,
    heading: HeadingInput | None,
    v_dop: Any,
    settings: InsSettings,
    p_ant_ecef_m: FloatArray,
    lever: FloatArray,
) -> tuple[LocalFrame, Any, FloatArray, FloatArray, FloatArray] | str:
    """The starting pose, velocity and their prior sigmas at epoch ``i``, or why there is none."""
    import gtsam

    sel = (imu.t_s >= t_s - settings.align_s) & (imu.t_s <= t_s)
    if not np.any(sel):
        sel = np.abs(imu.t_s - t_s) == np.min(np.abs(imu.t_s - t_s))
    f = imu.accel_mps2[sel]
    w = imu.gyro_radps[sel]
    f_mean = f.mean(axis=0)
    quiet = bool(
        np.all(np.abs(w - w.mean(axis=0)) <= settings.static_gyro_radps)
        and np.all(np.abs(f - f_mean) <= settings.static_accel_mps2)
        and abs(float(np.linalg.norm(f_mean)) - 9.8) <= settings.static_accel_mps2
    )
    speed = math.nan
    v_enu = np.zeros(3)
    sig_v_dop = math.nan
    frame = LocalFrame.at(p_ant_ecef_m)
    if v_dop is not None and bool(v_dop.ok[i]):
        v_enu = frame.rot_enu_ecef @ np.asarray(v_dop.v_ecef_mps[i])
        speed = float(np.hypot(v_enu[0], v_enu[1]))
        sig_v_dop = float(v_dop.sigma_v_mps[i])
    if heading is not None and np.isfinite(heading.heading_rad[i]):
        psi = float(heading.heading_rad[i])
        sig_yaw = max(float(heading.sigma_rad[i]), settings.prior_yaw_sigma_rad)
    elif speed >= settings.align_min_speed_mps:
        psi = math.atan2(v_enu[0], v_enu[1])
        sig_yaw = max(settings.prior_yaw_sigma_rad, 2.0 * sig_v_dop / speed)
    else:
        return f"not aligned: no AHRS heading and still or slower than {settings.align_min_speed_mps:g} m/s"
    # Still: a quiet IMU and (when there is one) a Doppler speed below 0.3 m/s (a quiet IMU alone cannot tell
    # rest from a constant velocity, and in a steady turn the specific force leans by v^2 / (r g)). Levelling
    # from the mean specific force when still; level (a road vehicle) with a looser prior otherwise.
    still = quiet and not speed >= 0.3
    rot = level_attitude(f_mean if still else np.array([0.0, 0.0, 1.0]), psi)
    t_imu = -rot @ lever  # antenna at the frame origin
    pose = gtsam.Pose3(gtsam.Rot3(rot), t_imu)
    tilt = settings.prior_tilt_sigma_rad * (1.0 if still else 3.0)
    # Pose3 tangent: rotation about the body axes first; the yaw is close to a rotation about body z
    sig_pose = np.array([tilt, tilt, sig_yaw, *([settings.prior_position_sigma_m] * 3)])
    if still:
        v0, sig_v = np.zeros(3), np.full(3, 0.05)
    elif math.isfinite(speed):
        v0, sig_v = v_enu, np.full(3, max(settings.prior_velocity_sigma_mps, 2.0 * sig_v_dop))
    else:
        v0, sig_v = np.zeros(3), np.full(3, 20.0)
    return frame, pose, v0, sig_pose, sig_v
