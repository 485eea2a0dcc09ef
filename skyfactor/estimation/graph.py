"""Per-epoch factor-graph positioning with GTSAM: the WLS problem as a graph, plain or with a robust kernel.

Each epoch is its own graph: one pseudorange factor (:mod:`skyfactor.factors`) per satellite used, on the
receiver position and one clock per constellation present (absent constellations have no clock variable). The
atmosphere, the variances and the elevation mask depend on the position, so they are frozen per iteration::

    repeat:  evaluate delays, variances, elevation mask at x_k (evaluate_records, as WLS does)
             build the graph with them frozen; one Gauss-Newton step (or an LM solve) -> x_{k+1}
    until    |x_{k+1} - x_k| < tol_m      (norm over position and clocks, metres)

With the plain Gaussian kernel this is WLS's Gauss-Newton iteration with the same rules (RTKLIB's: at least
3 + K satellites, GDOP <= max_gdop, chi-square reported), so it reaches the same fixed point; the covariance
is the marginal of the position from ``gtsam.Marginals`` on the last linearisation (WLS reports the inverse of
its last normal matrix). With a robust kernel (``fg-huber``, ``fg-cauchy``, ``fg-dcs``, ``fg-gm``), the first
iterations are plain until ``|dx| < robust_start_m``, then GTSAM's ``noiseModel.Robust`` reweights (IRLS).

Initial estimate: the last solution before the current batch of epochs (``batch_epochs`` epochs are iterated
in lockstep so that the atmosphere of the whole batch is evaluated in one vectorised call; ``batch_epochs =
1`` is the strict previous-epoch warm start). Without any previous solution the start is the Earth's centre
with no atmosphere in the first iteration, RTKLIB's cold start.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..factors.pseudorange import PseudorangeBlock, clock_key, position_key
from ..gnss.epoch import MeasurementTable
from ._records import evaluate_records
from .solution import EpochStatus, Solution
from .wls import WlsSettings, usable_records, validated_solution

__all__ = ["GraphOptimizer", "GraphSettings", "RobustKernel", "solve_graph"]

FloatArray = npt.NDArray[np.float64]


class GraphOptimizer(enum.Enum):
    """How each frozen graph is optimised."""

    GAUSS_NEWTON = "gauss-newton"
    """One GTSAM Gauss-Newton step per freeze (linearise, eliminate, update): WLS's iteration."""
    LEVENBERG_MARQUARDT = "levenberg-marquardt"
    """``gtsam.LevenbergMarquardtOptimizer`` to its own convergence on each frozen graph. It accepts a step only
    when the cost decreases, which round-off hides within ~1e-5 m of the optimum: use it for robustness far from
    the solution, not for exactness."""


class RobustKernel(enum.Enum):
    """M-estimator applied to each whitened pseudorange residual (``gtsam.noiseModel.mEstimator``)."""

    NONE = "none"
    HUBER = "huber"
    CAUCHY = "cauchy"
    DCS = "dcs"
    GEMAN_MCCLURE = "geman-mcclure"


DEFAULT_KERNEL_PARAM: dict[RobustKernel, float] = {
    RobustKernel.HUBER: 1.345,
    RobustKernel.CAUCHY: 2.3849,
    RobustKernel.DCS: 1.0,
    RobustKernel.GEMAN_MCCLURE: 1.0,
}
"""Default kernel parameters on whitened residuals (Huber and Cauchy: 95 % efficiency at the Gaussian)."""

ESTIMATOR_NAMES: dict[RobustKernel, str] = {
    RobustKernel.NONE: "fg",
    RobustKernel.HUBER: "fg-huber",
    RobustKernel.CAUCHY: "fg-cauchy",
    RobustKernel.DCS: "fg-dcs",
    RobustKernel.GEMAN_MCCLURE: "fg-gm",
}
"""Method name of each kernel (``Solution.estimator``)."""


@dataclass(frozen=True)
class GraphSettings:
    """Settings of the per-epoch graph estimator."""

    wls: WlsSettings = field(default_factory=WlsSettings)
    """Measurement model and validity rules, shared with WLS (systems, masks, weighting, atmosphere, GDOP)."""
    optimizer: GraphOptimizer = GraphOptimizer.GAUSS_NEWTON
    """Optimiser of each frozen graph."""
    kernel: RobustKernel = RobustKernel.NONE
    """Robust kernel on every pseudorange factor (``NONE``: Gaussian, the WLS solution)."""
    kernel_param: float | None = None
    """Kernel parameter on whitened residuals (``None``: :data:`DEFAULT_KERNEL_PARAM`)."""
    tol_m: float = 1e-4
    """Stop when ``|x_{k+1} - x_k| < tol_m`` (norm over position and clocks [m]). The iteration contracts
    linearly by rho ~ 1e-3 (the frozen troposphere depends on height), so x_{k+1} is within ~rho tol_m of the
    fixed point; round-off in 2e7 m pseudoranges makes steps below ~3e-8 m unreachable."""
    robust_tol_m: float = 1e-3
    """The same stopping rule for the robust (IRLS) iterations, which converge only linearly [m]."""
    max_iter: int = 100
    """Freezes (iterations) per epoch at most; an epoch not converged by then is ``diverged``."""
    robust_start_m: float = 1.0
    """Robust kernels are switched on once a plain step has ``|dx| < robust_start_m`` [m]."""
    batch_epochs: int = 16
    """Epochs iterated in lockstep, warm-started from the last solution before the batch (1: strict)."""
    extrapolate_s: float = 3.0
    """Start from the last two solutions extrapolated at constant rate (position and clocks) when they are at
    most this far apart in time [s] and the epoch at most this far after them (0: the last solution as is)."""
    lm_max_iter: int = 20
    """Levenberg-Marquardt iterations per frozen graph at most (``LEVENBERG_MARQUARDT`` only)."""

    def __post_init__(self) -> None:
        if not isinstance(self.optimizer, GraphOptimizer):
            raise ConfigError(f"optimizer must be a GraphOptimizer, got {self.optimizer!r}")
        if not isinstance(self.kernel, RobustKernel):
            raise ConfigError(f"kernel must be a RobustKernel, got {self.kernel!r}")
        if self.kernel_param is not None and not self.kernel_param > 0.0:
            raise ConfigError(f"kernel_param must be > 0 (whitened units), got {self.kernel_param}")
        if self.batch_epochs < 1 or self.max_iter < 1:
            raise ConfigError(
                f"batch_epochs and max_iter must be >= 1, got {self.batch_epochs} and {self.max_iter}"
            )
        if not self.tol_m > 0.0:
            raise ConfigError(f"tol_m must be > 0 m, got {self.tol_m}")

    @property
    def estimator_name(self) -> str:
        """Method name: ``fg``, ``fg-huber``, ``fg-cauchy``, ``fg-dcs`` or ``fg-gm``."""
        return ESTIMATOR_NAMES[self.kernel]

    @property
    def kernel_value(self) -> float:
        """The kernel parameter in use."""
        if self.kernel_param is not None:
            return float(self.kernel_param)
        return DEFAULT_KERNEL_PARAM.get(self.kernel, 0.0)


def m_estimator(kernel: RobustKernel, k: float) -> Any:
    import gtsam

    me = gtsam.noiseModel.mEstimator
    make = {
        RobustKernel.HUBER: me.Huber.Create,
        RobustKernel.CAUCHY: me.Cauchy.Create,
        RobustKernel.DCS: me.DCS.Create,
        RobustKernel.GEMAN_MCCLURE: me.GemanMcClure.Create,
    }[kernel]
    return make(k)


def solve_graph(
    table: MeasurementTable,
    iono_gps: FloatArray | None,
    settings: GraphSettings = GraphSettings(),
    *,
    iono_bds: FloatArray | None = None,
    exclude: npt.NDArray[np.bool_] | None = None,
    pr_offset_m: FloatArray | None = None,
    var_extra_m2: FloatArray | None = None,
    estimator: str | None = None,
) -> Solution:
    """Per-epoch factor-graph solutions of every epoch of ``table`` (same rules and output as ``solve_wls``).

    ``exclude`` (M,) records to leave out; ``pr_offset_m`` (M,) subtracted from the pseudoranges (e.g.
    estimated NLOS delays); ``var_extra_m2`` (M,) added to the variances; ``estimator`` overrides the method
    name (default :attr:`GraphSettings.estimator_name`).
    """
    import gtsam

    ws = settings.wls
    systems = tuple(ws.systems)
    k_sys = len(systems)
    nx = 3 + k_sys
    n_ep = table.n_epochs
    m = table.sat.shape[0]
    ep = table.epoch_index
    sys_col, base_ok = usable_records(table, ws, exclude)
    pr = table.pr_corr_m.copy()
    if pr_offset_m is not None:
        pr = pr - np.nan_to_num(pr_offset_m, nan=0.0)
    p_sv = np.nan_to_num(table.p_sv_ecef_m, nan=0.0)
    dts = np.nan_to_num(table.dt_sv_s, nan=0.0)
    var_eph = np.nan_to_num(table.var_eph_m2, nan=0.0)
    var_add = None if var_extra_m2 is None else np.nan_to_num(var_extra_m2, nan=0.0)
    tow_rec = table.tow_s[ep]

    status = np.full(n_ep, EpochStatus.DIVERGED.value, dtype="<U16")
    reason = np.full(n_ep, "", dtype="<U64")
    n_iter = np.zeros(n_ep, dtype=np.int64)
    cov = np.full((n_ep, 3, 3), np.nan)
    x_out = np.full((n_ep, nx), np.nan)
    n_used_out = np.zeros(n_ep, dtype=np.int64)
    chi2 = np.full(n_ep, np.nan)
    used_out = np.zeros(m, dtype=bool)
    res_out = np.full(m, np.nan)
    el_out = np.full(m, np.nan)
    az_out = np.full(m, np.nan)
    var_out = np.full(m, np.nan)
    present_out = np.zeros((n_ep, k_sys), dtype=bool)

    n_base = np.bincount(ep[base_ok], minlength=n_ep)
    no_meas = n_base == 0
    status[no_meas] = EpochStatus.NO_MEASUREMENTS.value
    reason[no_meas] = "no usable measurement"

    robust = settings.kernel is not RobustKernel.NONE
    m_est: Any = m_estimator(settings.kernel, settings.kernel_value) if robust else None
    key_x = position_key(0)
    key_clk = [clock_key(s, 0) for s in systems]
    key_clk_arr = np.array(key_clk, dtype=np.int64)
    lm_params = None
    if settings.optimizer is GraphOptimizer.LEVENBERG_MARQUARDT:
        lm_params = gtsam.LevenbergMarquardtParams()
        lm_params.setMaxIterations(settings.lm_max_iter)
        lm_params.setRelativeErrorTol(1e-14)
        lm_params.setAbsoluteErrorTol(1e-14)
        lm_params.setErrorTol(0.0)
    isotropic = gtsam.noiseModel.Isotropic.Sigma
    robust_create = gtsam.noiseModel.Robust.Create
    tol = settings.tol_m
    robust_tol = settings.robust_tol_m
    last_x: FloatArray | None = None
    prev_x: FloatArray | None = None
    t_ep = table.week.astype(np.float64) * 604800.0 + table.tow_s
    last_t = prev_t = 0.0

    b_ep = settings.batch_epochs
    for c0 in range(0, n_ep, b_ep):
        c1 = min(c0 + b_ep, n_ep)
        active = ~no_meas[c0:c1]
        if not np.any(active):
            continue
        x = np.zeros((c1 - c0, nx))
        cold = last_x is None
        if last_x is not None:
            x[:] = last_x
            lead = t_ep[c0:c1] - last_t
            if prev_x is not None and 0.0 < last_t - prev_t <= settings.extrapolate_s:
                near = lead <= settings.extrapolate_s
                rate = (last_x - prev_x) / (last_t - prev_t)
                x[near] += lead[near, None] * rate
        robust_on = np.zeros(c1 - c0, dtype=bool)
        r0, r1 = int(table.epoch_start[c0]), int(table.epoch_start[c1])
        for it in range(settings.max_iter):
            if not np.any(active):
                break
            rec = r0 + np.flatnonzero(active[ep[r0:r1] - c0] & base_ok[r0:r1])
            e_loc = ep[rec] - c0
            p_rx = x[e_loc, :3]
            with_atm = not cold or it > 0 or ws.atmosphere_first_iteration
            ev = evaluate_records(
                p_rx,
                p_sv[rec],
                tow_rec[rec],
                table.system[rec],
                table.freq_hz[rec],
                table.cn0_dbhz[rec],
                var_eph[rec],
                iono_gps=iono_gps,
                iono_bds=iono_bds,
                atmosphere=ws.atmosphere,
                weighting=ws.weighting,
                with_atmosphere=with_atm,
            )
            use = ev.el_rad >= ws.elev_mask_rad
            rec, e_loc = rec[use], e_loc[use]
            el, az, delay = ev.el_rad[use], ev.az_rad[use], ev.delay_m[use]
            var = ev.var_m2[use]
            if var_add is not None:
                var = var + var_add[rec]
            scol = sys_col[rec]
            n_used = np.bincount(e_loc, minlength=c1 - c0)
            present = np.zeros((c1 - c0, k_sys), dtype=bool)
            present[e_loc, scol] = True
            k_present = present.sum(axis=1)
            lack = active & (n_used < 3 + k_present)
            for il in np.flatnonzero(lack).tolist():
                status[c0 + il] = EpochStatus.TOO_FEW_SATS.value
                reason[c0 + il] = f"{n_used[il]} satellites for {3 + k_present[il]} unknowns"
            active &= ~lack
            bounds = np.searchsorted(e_loc, np.arange(c1 - c0 + 1)).tolist()
            # Gather once per iteration; each epoch below takes views.
            pr_r, psv_r, dts_r = pr[rec], p_sv[rec], dts[rec]
            sigma = np.sqrt(var).tolist()
            kclk_r = key_clk_arr[scol].tolist()
            for i in np.flatnonzero(active).tolist():
                a, b = bounds[i], bounds[i + 1]
                rr = rec[a:b]
                cols = scol[a:b]
                sys_here = np.flatnonzero(present[i]).tolist()
                block = PseudorangeBlock(pr_r[a:b], psv_r[a:b], dts_r[a:b], delay[a:b])
                sig = sigma[a:b]
                use_robust = bool(robust_on[i])
                noises: list[Any]
                if use_robust:
                    noises = [robust_create(m_est, isotropic(1, s)) for s in sig]
                else:
                    noises = [isotropic(1, s) for s in sig]
                graph = gtsam.NonlinearFactorGraph()
                for f in block.factors(key_x, kclk_r[a:b], noises):
                    graph.add(f)
                values = gtsam.Values()
                values.insertPoint3(key_x, x[i, :3])
                for j in sys_here:
                    values.insert(key_clk[j], x[i, 3 + j : 4 + j])
                x_new = x[i].copy()
                gfg = None
                try:
                    if lm_params is None:
                        gfg = graph.linearize(values)
                        delta = gfg.optimize()
                        x_new[:3] += delta.at(key_x)
                        for j in sys_here:
                            x_new[3 + j] += delta.at(key_clk[j])[0]
                    else:
                        result = gtsam.LevenbergMarquardtOptimizer(graph, values, lm_params).optimize()
                        x_new[:3] = result.atPoint3(key_x)
                        for j in sys_here:
                            x_new[3 + j] = result.atVector(key_clk[j])[0]
                except RuntimeError:
                    status[c0 + i] = EpochStatus.SINGULAR.value
                    reason[c0 + i] = "singular linear system (indeterminate graph)"
                    active[i] = False
                    continue
                step = float(np.linalg.norm(x_new - x[i]))
                n_iter[c0 + i] = it + 1
                x_lin = x[i].copy()
                x[i] = x_new
                if robust and not use_robust:
                    if step < settings.robust_start_m:
                        robust_on[i] = True
                    continue
                if step >= (robust_tol if use_robust else tol):
                    continue
                # Converged: report the covariance and residuals at the last linearisation point (as WLS).
                e_glob = c0 + i
                try:
                    if gfg is not None:
                        marg = gtsam.Marginals(gfg, values)
                    else:
                        fin = gtsam.Values()
                        fin.insertPoint3(key_x, x_new[:3])
                        for j in sys_here:
                            fin.insert(key_clk[j], x_new[3 + j : 4 + j])
                        marg = gtsam.Marginals(graph, fin)
                        x_lin = x_new
                    cov[e_glob] = marg.marginalCovariance(key_x)
                except RuntimeError:
                    status[e_glob] = EpochStatus.SINGULAR.value
                    reason[e_glob] = "singular marginal covariance"
                    active[i] = False
                    continue
                res = block.residual_m(x_lin[:3], x_lin[3 + cols])
                x_out[e_glob] = x_new
                n_used_out[e_glob] = b - a
                present_out[e_glob] = present[i]
                used_out[rr] = True
                res_out[rr] = res
                el_out[rr] = el[a:b]
                az_out[rr] = az[a:b]
                var_out[rr] = var[a:b]
                chi2[e_glob] = float(np.sum(res * res / var[a:b]))
                status[e_glob] = EpochStatus.OK.value
                active[i] = False
        for il in np.flatnonzero(active).tolist():
            reason[c0 + il] = f"not converged in {settings.max_iter} iterations"
        ok_chunk = np.flatnonzero(status[c0:c1] == EpochStatus.OK.value)
        if ok_chunk.size:
            # Clocks of constellations absent from that epoch keep their start value (0 at a cold start).
            if ok_chunk.size >= 2:
                prev_x, prev_t = x_out[c0 + ok_chunk[-2]].copy(), float(t_ep[c0 + ok_chunk[-2]])
            else:
                prev_x, prev_t = last_x, last_t
            last_x, last_t = x_out[c0 + ok_chunk[-1]].copy(), float(t_ep[c0 + ok_chunk[-1]])

    return validated_solution(
        estimator or settings.estimator_name,
        table,
        ws,
        status=status,
        reason=reason,
        x_out=x_out,
        cov=cov,
        n_used=n_used_out,
        present=present_out,
        chi2=chi2,
        n_iter=n_iter,
        used=used_out,
        res=res_out,
        el=el_out,
        az=az_out,
        var=var_out,
    )
