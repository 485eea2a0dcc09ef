"""Sliding-window factor graph (GTSAM fixed-lag smoother): pseudoranges, Doppler, motion and clock models, heading.

State of epoch ``k``: position ``x_k`` (``Point3``, ECEF m), velocity ``v_k`` (``Point3``, ECEF m/s), one clock
bias per constellation ``g_k``, ``c_k``, ... [m] and one common clock drift ``d_k`` [m/s]. Factors per epoch::

    pseudorange (LOS, or corrected NLOS with inflated noise)   on (x_k, clock_k of the satellite's system)
    range rate from Doppler                                    on (x_k, v_k, d_k)
    white-noise acceleration                                   on (x_{k-1}, v_{k-1}, x_k, v_k)
    clock biases + drift random walks                          on (clocks_{k-1}, d_{k-1}, clocks_k, d_k)
    AHRS heading (only when moving)                            on v_k

(:mod:`skyfactor.factors.pseudorange`, :mod:`~skyfactor.factors.doppler`, :mod:`~skyfactor.factors.motion`,
:mod:`~skyfactor.factors.heading`.) Pseudorange and Doppler factors may carry a robust kernel. The states of
the last ``lag_s`` seconds are kept by ``gtsam.IncrementalFixedLagSmoother`` (iSAM2) or
``gtsam.BatchFixedLagSmoother``; older ones are marginalised. An IMU preintegration factor
(``CombinedImuFactor`` on a ``Pose3`` + velocity + bias per state, with a lever arm) would be one more factor
between consecutive states; the velocity key is shared, the position key would become a pose.

Frozen per record, evaluated once for the whole recording (vectorised, with the function WLS uses,
:func:`skyfactor.estimation.records.evaluate_records`): elevation, ionosphere + troposphere and the variance,
at the epoch's WLS position (or the last one before it). A few metres of position error change them by
millimetres.

Epoch handling, every input epoch gets a row:

- no usable pseudorange: ``no_measurements``, no state is added (the next state bridges the gap);
- the window starts (first epoch, after a gap longer than ``max_gap_s``, after a failed update) from the epoch's
  WLS solution, with loose priors; while WLS has no solution the epoch is reported with WLS's status;
- a clock jump (the median pseudorange clock of a constellation off the predicted clock by more than
  ``clock_jump_m``) cuts that constellation's clock chain: the new clock starts free.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..factors.doppler import DopplerBlock, drift_key, range_rate_from_doppler_mps, velocity_key
from ..factors.heading import heading_factor
from ..factors.motion import clock_factor, wna_factor
from ..factors.noise import NlosNoiseSettings
from ..factors.pseudorange import PseudorangeBlock, clock_key, position_key
from ..gnss.epoch import MeasurementTable
from ..gnss.frames import ecef_to_llh, rot_enu_ecef
from ..gnss.weighting import Cn0ElevationWeighting
from .assemble import sequential_solution
from .graph import DEFAULT_KERNEL_PARAM, RobustKernel, m_estimator
from .inputs import estimator_records, last_solved_index
from .integrity import RCOND_MIN, normal_rcond
from .nlos import UncorrectedNlos, corrected_nlos
from .records import evaluate_records
from .self_tuning import NoiseTuning, correlation_inflation, tune_noise
from .solution import EpochStatus, Estimator, Solution
from .wls import WlsSettings, history_checked, solve_wls

__all__ = [
    "HeadingInput",
    "PerceptionInput",
    "SmootherKind",
    "WindowCovariance",
    "WindowOutput",
    "WindowResult",
    "WindowSettings",
    "run_window",
    "solve_window",
]

FloatArray = npt.NDArray[np.float64]

SECONDS_PER_WEEK = 604800.0


class SmootherKind(enum.Enum):
    """Which GTSAM fixed-lag smoother keeps the window."""

    INCREMENTAL = "incremental"
    """``gtsam.IncrementalFixedLagSmoother`` (iSAM2): relinearises only what changed; fast."""
    BATCH = "batch"
    """``gtsam.BatchFixedLagSmoother``: Levenberg-Marquardt over the whole window at every epoch."""


class WindowOutput(enum.Enum):
    """Which estimate of each epoch the solution reports."""

    NEWEST = "newest"
    """The estimate when the epoch was the newest state (causal, real time)."""
    SMOOTHED = "smoothed"
    """The last estimate before the state left the window (fixed-lag smoothed, ``lag_s`` of delay)."""


class WindowCovariance(enum.Enum):
    """The position covariance the window reports."""

    SMOOTHER = "smoother"
    """The smoother's marginal as it is: every pseudorange error taken as white and independent (too small
    where errors persist: urban multipath, broadcast orbits and ionosphere)."""
    CORRELATED = "correlated"
    """The marginal ``P`` scaled for the recording's own noise level and error correlation:
    ``s^2 (1 + rho beta) / (1 - rho beta) P`` with ``s^2`` the WLS a-posteriori variance factor, ``rho =
    exp(-dt / tau)`` the residuals' correlation over the time step and ``beta = 1 - 1 / N`` the memory of the
    window, ``N = tr(P_wls) / tr(P)`` the number of epochs' worth of information it holds (the variance of an
    AR(1) error through an exponential-memory average, :mod:`skyfactor.estimation.self_tuning`)."""


@dataclass(frozen=True)
class WindowSettings:
    """Settings of the sliding-window estimator (defaults tuned on the Hong Kong 2019 u-blox drive)."""

    wls: WlsSettings = field(default_factory=lambda: WlsSettings(weighting=Cn0ElevationWeighting()))
    """Measurement model shared with WLS (systems, elevation and C/N0 masks, weighting, atmosphere) and the
    settings of the WLS solve that starts the window."""
    lag_s: float = 3.0
    """Smoother lag: states older than ``t_newest - lag_s`` are marginalised [s]."""
    smoother: SmootherKind = SmootherKind.INCREMENTAL
    """Fixed-lag smoother implementation."""
    output: WindowOutput = WindowOutput.NEWEST
    """Which estimate of each epoch is reported."""
    kernel: RobustKernel = RobustKernel.CAUCHY
    """Robust kernel on every pseudorange factor (whitened residual)."""
    kernel_param: float | None = None
    """Pseudorange kernel parameter (``None``: the graph estimator's default for the kernel)."""
    doppler: bool = True
    """Use Doppler (range-rate) factors."""
    doppler_sigma_mps: float = 0.3
    """Standard deviation of a range rate from Doppler [m/s]."""
    doppler_kernel: RobustKernel = RobustKernel.HUBER
    """Robust kernel on every Doppler factor."""
    doppler_kernel_param: float | None = None
    """Doppler kernel parameter (``None``: the default for the kernel)."""
    q_horizontal_m2ps3: float = 1.0
    """Spectral density of the horizontal (east, north) white-noise acceleration [m^2/s^3]."""
    q_vertical_m2ps3: float = 0.1
    """Spectral density of the vertical white-noise acceleration [m^2/s^3]."""
    q_clock_m2ps: float = 1.0
    """Random walk of each clock bias beyond the drift [m^2/s] (oscillator phase noise, inter-system drift)."""
    q_drift_m2ps3: float = 1.0
    """Random walk of the clock drift [m^2/s^3]."""
    clock_jump_m: float = 1000.0
    """A constellation's clock is cut (re-estimated freely) when its measured clock is off the prediction by
    more than this [m] (receiver millisecond jumps are 3e5 m)."""
    max_gap_s: float = 10.0
    """A time step longer than this restarts the window from WLS [s]."""
    heading_min_speed_mps: float = 1.0
    """The heading factor is on only when the horizontal speed (predicted, and at linearisation) exceeds this
    [m/s]."""
    nlos_noise: NlosNoiseSettings = field(default_factory=NlosNoiseSettings)
    """Noise inflation of corrected-NLOS pseudoranges (with perception inputs)."""
    prior_position_sigma_m: float = 100.0
    """Sigma of the loose prior on the first position of a window, at the WLS solution [m]."""
    prior_velocity_sigma_mps: float = 50.0
    """Sigma of the loose prior on the first velocity, at zero [m/s]."""
    prior_clock_sigma_m: float = 1e5
    """Sigma of the loose prior on a clock bias that starts free [m]."""
    prior_drift_sigma_mps: float = 1e3
    """Sigma of the loose prior on the first clock drift, at zero [m/s]."""
    relinearize_threshold: float = 0.1
    """iSAM2 relinearises a variable when its update exceeds this (m, m/s)."""
    extra_iterations: int = 0
    """Additional smoother updates (iterations) per epoch beyond the one that adds the epoch."""
    pr_variance_factor: float | None = 1.0
    """Multiplier of the weighting template's pseudorange variances in the factors; ``None``: the recording's own
    a-posteriori variance factor of its WLS fit (:func:`skyfactor.estimation.self_tuning.variance_factor`)."""
    pr_correlation_time_s: float | None = 0.0
    """Correlation time of pseudorange errors in the factors [s]: a pseudorange ``dt`` after the previous state
    has its variance inflated by ``(1 + rho) / (1 - rho)``, ``rho = exp(-dt / tau)``, its kernel threshold in
    metres kept; ``None``: estimated from the recording's WLS residuals; 0: white errors (no inflation). Off by
    default: measured on Hong Kong 2019 it costs accuracy (README)."""
    covariance: WindowCovariance = field(default_factory=lambda: WindowCovariance.CORRELATED)
    """How the reported position covariance is obtained from the smoother's marginal."""

    def __post_init__(self) -> None:
        for name in ("lag_s", "doppler_sigma_mps", "q_horizontal_m2ps3", "q_vertical_m2ps3", "q_clock_m2ps",
                     "q_drift_m2ps3", "clock_jump_m", "max_gap_s", "heading_min_speed_mps",
                     "prior_position_sigma_m", "prior_velocity_sigma_mps", "prior_clock_sigma_m",
                     "prior_drift_sigma_mps", "relinearize_threshold"):  # fmt: skip
            value = getattr(self, name)
            if not value > 0.0:
                raise ConfigError(f"window setting {name} must be > 0, got {value}")
        for name in ("smoother", "output", "kernel", "doppler_kernel", "covariance"):
            want = {"smoother": SmootherKind, "output": WindowOutput, "covariance": WindowCovariance}.get(
                name, RobustKernel
            )
            if not isinstance(getattr(self, name), want):
                raise ConfigError(
                    f"window setting {name} must be a {want.__name__}, got {getattr(self, name)!r}"
                )
        for name in ("pr_variance_factor", "pr_correlation_time_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(
                    f"window setting {name} must be >= 0 and finite (or None: self-tuned), got {value}"
                )
        if self.pr_variance_factor == 0.0:
            raise ConfigError("window setting pr_variance_factor must be > 0 (or None: self-tuned), got 0.0")
        if self.extra_iterations < 0:
            raise ConfigError(f"window setting extra_iterations must be >= 0, got {self.extra_iterations}")


@dataclass(frozen=True)
class HeadingInput:
    """AHRS heading per epoch (E epochs of the measurement table)."""

    heading_rad: FloatArray
    """(E,) heading, clockwise from north [rad]; NaN where there is none."""
    sigma_rad: FloatArray
    """(E,) standard deviation of the heading as a direction of travel [rad]."""


@dataclass(frozen=True)
class PerceptionInput:
    """Camera/LiDAR results per measurement record (M records of the measurement table)."""

    cls: npt.NDArray[np.int8]
    """(M,) :class:`~skyfactor.perception.classes.Visibility` code of each record."""
    confidence: FloatArray
    """(M,) probability that the class is right, in [0, 1]."""
    reflection_delay_m: FloatArray
    """(M,) estimated reflection delay of NLOS records [m] (NaN when none: the record is left out)."""
    delay_spread_m: FloatArray
    """(M,) spread of the reflector candidates' delays [m] (the ``s_d`` of the NLOS noise model)."""


def _noise(sigmas: FloatArray, m_est: Any) -> list[Any]:
    import gtsam

    iso = gtsam.noiseModel.Isotropic.Sigma
    if m_est is None:
        return [iso(1, s) for s in sigmas.tolist()]
    rob = gtsam.noiseModel.Robust.Create
    return [rob(m_est, iso(1, s)) for s in sigmas.tolist()]


def _make_smoother(settings: WindowSettings) -> Any:
    import gtsam

    if settings.smoother is SmootherKind.BATCH:
        return gtsam.BatchFixedLagSmoother(settings.lag_s)
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(settings.relinearize_threshold)
    params.relinearizeSkip = 1
    params.findUnusedFactorSlots = True
    return gtsam.IncrementalFixedLagSmoother(settings.lag_s, params)


@dataclass(frozen=True)
class WindowResult:
    """What :func:`run_window` produced: the solution and the states a :class:`Solution` has no field for."""

    solution: Solution
    """Per-epoch positions, clocks, covariances and statuses (method ``window``)."""
    v_ecef_mps: FloatArray
    """(E, 3) receiver velocity, ECEF [m/s] (NaN where not solved; the newest estimate)."""
    drift_mps: FloatArray
    """(E,) receiver clock drift [m/s] (NaN where not solved)."""
    heading_used: npt.NDArray[np.bool_]
    """(E,) a heading factor was added at the epoch."""
    noise: NoiseTuning | None = None
    """The pseudorange noise parameters the recording's WLS residuals gave (``None`` when both were set)."""


def check_window_inputs(
    n_ep: int, m: int, heading: HeadingInput | None, perception: PerceptionInput | None
) -> None:
    """Raise :class:`ConfigError` unless ``heading`` has one value per epoch (``n_ep``) and ``perception`` one per
    measurement record (``m``) (the window's and the GNSS/INS window's side inputs)."""
    if heading is not None and (heading.heading_rad.shape != (n_ep,) or heading.sigma_rad.shape != (n_ep,)):
        raise ConfigError(
            f"heading input must have one value per epoch ({n_ep}), got {heading.heading_rad.shape} and "
            f"{heading.sigma_rad.shape}"
        )
    if perception is not None:
        for name in ("cls", "confidence", "reflection_delay_m", "delay_spread_m"):
            if getattr(perception, name).shape != (m,):
                raise ConfigError(
                    f"perception input {name} must have one value per measurement record ({m}), "
                    f"got shape {getattr(perception, name).shape}"
                )


def solve_window(
    table: MeasurementTable,
    iono_gps: FloatArray | None,
    settings: WindowSettings = WindowSettings(),
    *,
    iono_bds: FloatArray | None = None,
    heading: HeadingInput | None = None,
    perception: PerceptionInput | None = None,
) -> Solution:
    """Sliding-window solutions of every epoch of ``table`` (one row per epoch, see the module docstring).

    ``heading`` optional AHRS heading per epoch; ``perception`` optional visibility and NLOS delays per record
    (NLOS records with a delay become corrected-NLOS factors with the inflated noise of
    :func:`skyfactor.estimation.nlos.corrected_nlos`; NLOS records without one are left out).
    """
    return run_window(
        table, iono_gps, settings, iono_bds=iono_bds, heading=heading, perception=perception
    ).solution


def run_window(
    table: MeasurementTable,
    iono_gps: FloatArray | None,
    settings: WindowSettings = WindowSettings(),
    *,
    iono_bds: FloatArray | None = None,
    heading: HeadingInput | None = None,
    perception: PerceptionInput | None = None,
) -> WindowResult:
    """:func:`solve_window` with the velocities, clock drifts and heading use as well."""
    import gtsam

    ws = settings.wls
    systems = tuple(ws.systems)
    k_sys = len(systems)
    n_ep = table.n_epochs
    m = table.sat.shape[0]
    ep = table.epoch_index
    check_window_inputs(n_ep, m, heading, perception)
    # --- Start points and per-record frozen quantities, vectorised over the recording. ---
    wls = solve_wls(table, iono_gps, ws, iono_bds=iono_bds, estimator=Estimator.WLS)
    # The records WLS's integrity tests left out (no geometry allows them, gross errors) stay out here too.
    wls_reason = np.full(m, "", dtype="<U96") if wls.record_reason is None else wls.record_reason
    inputs = estimator_records(table, ws, wls_reason != "")
    sys_col, usable, own_reason = inputs.sys_col, inputs.usable, inputs.screen_reason
    record_reason = np.where(wls_reason != "", wls_reason, own_reason)
    wls_ok = wls.ok
    last_ok = last_solved_index(wls_ok)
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
            p_eval[ep[rec]],
            p_sv[rec],
            table.tow_s[ep[rec]],
            table.system[rec],
            table.freq_hz[rec],
            table.cn0_dbhz[rec],
            inputs.var_eph_m2[rec],
            iono_gps=iono_gps,
            iono_bds=iono_bds,
            atmosphere=ws.atmosphere,
            weighting=ws.weighting,
            llh_rx=llh_ep[ep[rec]],
        )
        el[rec], az[rec], delay[rec], var[rec] = ev.el_rad, ev.az_rad, ev.atmos_delay_m, ev.var_m2
    use = base_ok & (np.nan_to_num(el, nan=-1.0) >= ws.elev_mask_rad)
    if perception is not None:
        corr = corrected_nlos(
            perception.cls,
            perception.confidence,
            perception.reflection_delay_m,
            perception.delay_spread_m,
            var,
            uncorrected=UncorrectedNlos.EXCLUDE,
            noise=settings.nlos_noise,
            considered=use,
        )
        use &= ~corr.exclude
        pr = pr - corr.pr_offset_m
        var = corr.var_m2
    need = settings.pr_variance_factor is None or settings.pr_correlation_time_s is None
    tuning = (
        _noise_tuning(table, wls, sys_col)
        if need or settings.covariance is WindowCovariance.CORRELATED
        else None
    )
    s2 = settings.pr_variance_factor
    if s2 is None:
        s2 = tuning.variance_factor if tuning is not None else 1.0
    tau_s = settings.pr_correlation_time_s
    if tau_s is None:
        tau_s = tuning.correlation_time_s if tuning is not None else 0.0
    var = var * s2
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

    pr_kernel = None
    pr_kernel_k = 0.0
    if settings.kernel is not RobustKernel.NONE:
        pr_kernel_k = (
            settings.kernel_param
            if settings.kernel_param is not None
            else DEFAULT_KERNEL_PARAM[settings.kernel]
        )
        pr_kernel = m_estimator(settings.kernel, pr_kernel_k)
    dop_kernel = None
    if settings.doppler_kernel is not RobustKernel.NONE:
        k = (
            settings.doppler_kernel_param
            if settings.doppler_kernel_param is not None
            else DEFAULT_KERNEL_PARAM[settings.doppler_kernel]
        )
        dop_kernel = m_estimator(settings.doppler_kernel, k)
    q_enu = np.array([settings.q_horizontal_m2ps3, settings.q_horizontal_m2ps3, settings.q_vertical_m2ps3])
    t_abs = table.week.astype(np.float64) * SECONDS_PER_WEEK + table.tow_s

    # --- Outputs. ---
    status = np.full(n_ep, EpochStatus.NO_MEASUREMENTS.value, dtype="<U16")
    reason = np.full(n_ep, "no usable measurement", dtype="<U96")
    # WLS's suspect epochs keep no record in use here: they stay suspect, for WLS's reason.
    wls_suspect = wls.status == EpochStatus.SUSPECT.value
    status[wls_suspect] = EpochStatus.SUSPECT.value
    reason[wls_suspect] = wls.reason[wls_suspect]
    p_out = np.full((n_ep, 3), np.nan)
    v_out = np.full((n_ep, 3), np.nan)
    d_out = np.full(n_ep, np.nan)
    heading_used = np.zeros(n_ep, dtype=bool)
    clk_out = np.full((n_ep, k_sys), np.nan)
    cov_out = np.full((n_ep, 3, 3), np.nan)
    n_sats = np.zeros(n_ep, dtype=np.int64)
    n_iter = np.zeros(n_ep, dtype=np.int64)
    chi2 = np.full(n_ep, np.nan)
    used = np.zeros(m, dtype=bool)
    res_out = np.full(m, np.nan)
    present_out = np.zeros((n_ep, k_sys), dtype=bool)

    prior_iso = gtsam.noiseModel.Isotropic.Sigma
    smoother: Any = None
    t0 = 0.0
    last_i = -1
    last_t = -np.inf
    last_p = np.zeros(3)
    last_v = np.zeros(3)
    last_d = 0.0
    last_clk: dict[int, float] = {}  # system column -> clock [m] of the last state
    window: list[
        tuple[int, FloatArray, dict[int, int]]
    ] = []  # (epoch, ..., clock keys) of states in the window
    clk_keys_of: dict[int, dict[int, int]] = {}
    smoothed = settings.output is WindowOutput.SMOOTHED
    n_info = 1.0  # epochs' worth of information the window holds (the last one measured)

    for i in range(n_ep):
        a, b = int(table.epoch_start[i]), int(table.epoch_start[i + 1])
        rows = a + np.flatnonzero(use[a:b])
        if rows.size == 0:
            continue
        dt = float(t_abs[i] - last_t)
        restart = smoother is None or dt > settings.max_gap_s or dt <= 0.0
        if restart and not wls_ok[i]:
            status[i] = wls.status[i]
            reason[i] = f"window not started: {wls.reason[i] or wls.status[i]}"[:64]
            smoother = None
            continue
        cols = sys_col[rows]
        block = PseudorangeBlock(pr[rows], p_sv[rows], dts[rows], delay[rows])
        xk, vk, dk = position_key(i), velocity_key(i), drift_key(i)
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        stamps = gtsam.FixedLagSmootherKeyTimestampMap()
        if restart:
            smoother = _make_smoother(settings)
            window = []
            clk_keys_of = {}
            t0 = float(t_abs[i])
            p0 = wls.p_ecef_m[i].copy()
            v0 = np.zeros(3)
            d0 = 0.0
            graph.add(gtsam.PriorFactorPoint3(xk, p0, prior_iso(3, settings.prior_position_sigma_m)))
            graph.add(gtsam.PriorFactorPoint3(vk, v0, prior_iso(3, settings.prior_velocity_sigma_mps)))
            graph.add(
                gtsam.PriorFactorVector(dk, np.array([d0]), prior_iso(1, settings.prior_drift_sigma_mps))
            )
            prev_clk: dict[int, float] = {}
        else:
            p0 = last_p + last_v * dt
            v0 = last_v.copy()
            d0 = last_d
            prev_clk = {j: c + last_d * dt for j, c in last_clk.items()}
        t_rel = float(t_abs[i]) - t0
        # Clocks: predicted (chained), or started free (new constellation, clock jump, window start).
        r0, _ = block.at(p0)
        clk_now: dict[int, float] = dict(prev_clk)
        free: set[int] = set()
        for j in np.unique(cols).tolist():
            b_meas = float(np.median(r0[cols == j]))
            if j in prev_clk and abs(b_meas - prev_clk[j]) <= settings.clock_jump_m:
                continue
            free.add(j)
            clk_now[j] = (
                b_meas if not restart or not np.isfinite(wls.clock_m[i, j]) else float(wls.clock_m[i, j])
            )
        keys_now = {j: clock_key(systems[j], i) for j in clk_now}
        chained = [j for j in clk_now if j not in free]
        for j, val in clk_now.items():
            values.insert(keys_now[j], np.array([val]))
            stamps.insert((keys_now[j], t_rel))
            if j in free:
                graph.add(
                    gtsam.PriorFactorVector(
                        keys_now[j], np.array([val]), prior_iso(1, settings.prior_clock_sigma_m)
                    )
                )
        values.insert(xk, p0)
        values.insert(vk, v0)
        values.insert(dk, np.array([d0]))
        for key in (xk, vk, dk):
            stamps.insert((key, t_rel))

        # Time-correlated errors: the information, not the outlier threshold, is what the inflation lowers,
        # so the kernel's threshold in metres (k sigma) stays where it was.
        inflation = 1.0 if restart else float(correlation_inflation(dt, tau_s))
        var[rows] *= inflation
        sigma_rows = sigma[rows] * math.sqrt(inflation)
        kern = pr_kernel
        if pr_kernel is not None and inflation != 1.0:
            kern = m_estimator(settings.kernel, pr_kernel_k / math.sqrt(inflation))
        for f in block.factors(xk, [keys_now[c] for c in cols.tolist()], _noise(sigma_rows, kern)):
            graph.add(f)
        drows = rows[dop_ok[rows]]
        if drows.size:
            dblock = DopplerBlock(rr_mps[drows], p_sv[drows], v_sv[drows], ddts[drows])
            noises = _noise(np.full(drows.size, settings.doppler_sigma_mps), dop_kernel)
            for f in dblock.factors(xk, vk, dk, noises):
                graph.add(f)
        llh0 = ecef_to_llh(p0)
        rot = rot_enu_ecef(float(llh0[0]), float(llh0[1]))
        if not restart:
            graph.add(wna_factor(position_key(last_i), velocity_key(last_i), xk, vk, dt, q_enu, rot))
            prev_keys = clk_keys_of[last_i]
            graph.add(
                clock_factor(
                    [prev_keys[j] for j in chained],
                    drift_key(last_i),
                    [keys_now[j] for j in chained],
                    dk,
                    dt,
                    settings.q_clock_m2ps,
                    settings.q_drift_m2ps3,
                )
            )
            if heading is not None and np.isfinite(heading.heading_rad[i]):
                v_h = rot[:2] @ v0
                if float(np.hypot(v_h[0], v_h[1])) >= settings.heading_min_speed_mps:
                    heading_used[i] = True
                    graph.add(
                        heading_factor(
                            vk,
                            float(heading.heading_rad[i]),
                            float(heading.sigma_rad[i]),
                            rot,
                            settings.heading_min_speed_mps,
                        )
                    )
        try:
            smoother.update(graph, values, stamps)
            for _ in range(settings.extra_iterations):
                smoother.update()
            p_new = np.asarray(smoother.calculateEstimatePoint3(xk))
            v_new = np.asarray(smoother.calculateEstimatePoint3(vk))
            d_new = float(smoother.calculateEstimateVector(dk)[0])
            clk_new = {j: float(smoother.calculateEstimateVector(kk)[0]) for j, kk in keys_now.items()}
            if settings.smoother is SmootherKind.INCREMENTAL:
                cov = np.asarray(smoother.marginalCovariance(xk))
            else:  # no marginalCovariance on BatchFixedLagSmoother in Python: marginals of its window graph
                marg = gtsam.Marginals(smoother.getFactors(), smoother.calculateEstimate())
                cov = np.asarray(marg.marginalCovariance(xk))
        except RuntimeError as exc:
            status[i] = EpochStatus.SINGULAR.value
            reason[i] = f"smoother update failed ({str(exc).splitlines()[0][:40]}); restarting"[:64]
            smoother = None
            continue
        # The conditioning rule of WLS and the graph, on the position's marginal (its eigenvalue ratio is that
        # of the information matrix), and a finite state; otherwise the window restarts at the next epoch.
        cov_rcond = float(normal_rcond(cov))
        if not (cov_rcond >= RCOND_MIN and np.all(np.isfinite(p_new)) and np.all(np.isfinite(v_new))):
            status[i] = EpochStatus.SINGULAR.value
            reason[i] = f"window state not determined (rcond {cov_rcond:.1e}); restarting"
            smoother = None
            continue
        clk_keys_of[i] = keys_now
        last_i, last_t = i, float(t_abs[i])
        last_p, last_v, last_d, last_clk = p_new, v_new, d_new, clk_new
        status[i] = EpochStatus.OK.value
        reason[i] = ""
        p_out[i], v_out[i], d_out[i] = p_new, v_new, d_new
        for j, c in clk_new.items():
            clk_out[i, j] = c
        if tuning is not None and settings.covariance is WindowCovariance.CORRELATED:
            if wls_ok[i]:
                n_info = max(float(np.trace(wls.cov_ecef_m2[i]) / max(np.trace(cov), 1e-12)), 1.0)
            step_s = dt if not restart else tuning.interval_s
            cov = cov * _correlated_scale(tuning, s2, step_s, n_info, factors_correlated=tau_s > 0.0)
        cov_out[i] = cov
        n_sats[i] = rows.size
        n_iter[i] = 1 + settings.extra_iterations
        present_out[i, np.unique(cols)] = True
        res = block.residual_m(p_new, np.array([clk_new[c] for c in cols.tolist()]))
        used[rows] = True
        res_out[rows] = res
        chi2[i] = float(np.sum(res * res / var[rows]))
        if smoothed:
            window.append((i, t_abs[i], keys_now))
            window = [w for w in window if t_abs[i] - w[1] <= settings.lag_s]
            for j_ep, _, kk in window[:-1]:
                p_out[j_ep] = np.asarray(smoother.calculateEstimatePoint3(position_key(j_ep)))
                for j, key in kk.items():
                    clk_out[j_ep, j] = float(smoother.calculateEstimateVector(key)[0])

    sol = sequential_solution(
        Estimator.WINDOW, systems, table, status=status, reason=reason, p_ecef_m=p_out, clock_m=clk_out,
        cov_ecef_m2=cov_out, n_sats=n_sats, present=present_out, chi2=chi2, n_iter=n_iter,
        residual_m=res_out, used=used, el_rad=el, az_rad=az, var_m2=var, use=use, record_reason=record_reason,
    )  # fmt: skip
    sol = history_checked(sol, ep, ws.integrity)
    ok = sol.ok
    return WindowResult(
        solution=sol,
        v_ecef_mps=np.where(ok[:, None], v_out, np.nan),
        drift_mps=np.where(ok, d_out, np.nan),
        heading_used=heading_used & ok,
        noise=tuning,
    )


def _correlated_scale(
    tuning: NoiseTuning, s2_used: float, dt_s: float, n_info: float, *, factors_correlated: bool
) -> float:
    """Covariance multiplier of :attr:`WindowCovariance.CORRELATED` (the factors already carry ``s2_used``, and
    the correlation when ``factors_correlated``)."""
    tau = 0.0 if factors_correlated else tuning.correlation_time_s
    rho = math.exp(-dt_s / tau) if tau > 0.0 and dt_s > 0.0 else 0.0
    rb = rho * (1.0 - 1.0 / n_info)
    return tuning.variance_factor / s2_used * (1.0 + rb) / (1.0 - rb)


def _noise_tuning(table: MeasurementTable, wls: Solution, sys_col: npt.NDArray[np.int64]) -> NoiseTuning:
    """The recording's own noise parameters from its WLS fit (:func:`skyfactor.estimation.self_tuning.tune_noise`)."""
    ep = table.epoch_index
    used = wls.used & np.isfinite(wls.residual_m) & (wls.var_m2 > 0.0)
    n_ep = table.n_epochs
    n_sys = np.zeros(n_ep, dtype=np.int64)
    if np.any(used):
        pairs = np.unique(np.stack([ep[used], sys_col[used]], axis=1), axis=0)
        n_sys = np.bincount(pairs[:, 0], minlength=n_ep)
    n_used = np.bincount(ep[used], minlength=n_ep)
    dof = np.where(wls.ok, n_used - 3 - n_sys, 0)
    z = np.where(used, wls.residual_m / np.sqrt(np.where(used, wls.var_m2, 1.0)), np.nan)
    t_abs = table.week.astype(np.float64) * SECONDS_PER_WEEK + table.tow_s
    return tune_noise(wls.chi2, dof, z, table.sat, t_abs[ep], t_abs)
