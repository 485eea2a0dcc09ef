"""Per-epoch factor-graph positioning with GTSAM: the WLS problem as a graph, plain or with a robust kernel.

Each epoch is its own graph: one pseudorange factor (:mod:`skyfactor.factors`) per satellite used, on the
receiver position and one clock per constellation present (absent constellations have no clock variable). The
atmosphere, the variances and the elevation mask depend on the position, so they are frozen per iteration::

    repeat:  evaluate delays, variances, elevation mask at x_k (evaluate_records, as WLS does)
             build the graph with them frozen; one Gauss-Newton step (or an LM solve) -> x_{k+1}
    until    |x_{k+1} - x_k| < tol_m      (norm over position and clocks, metres)

With the plain Gaussian kernel this is WLS's Gauss-Newton iteration with the same rules (RTKLIB's: at least
3 + K satellites, GDOP <= max_gdop, chi-square reported), so it reaches the same fixed point; the covariance
is GTSAM's marginal of the position on the last linearisation (WLS reports the inverse of its last normal
matrix). With a robust kernel (``fg-huber``, ``fg-cauchy``, ``fg-dcs``, ``fg-gm``), the first iterations are
plain until ``|dx| < robust_start_m``, then GTSAM's ``noiseModel.Robust`` reweights (IRLS).

Initial estimate (:class:`GraphStart`): by default each epoch's WLS solution, from which the first step is
already below ``tol_m`` (one linearisation per epoch when the graph and WLS agree, and more where they do not);
or the last graph solution before the current batch, extrapolated. Without any solution the start is the
Earth's centre with no atmosphere in the first iteration, RTKLIB's cold start.

Speed: the ``batch_epochs`` epochs of a batch are iterated in lockstep. Per iteration, their records are
evaluated in one vectorised call, their factors share one :class:`~skyfactor.factors.PseudorangeBlock` (the
measurement equation evaluated once for the batch; the factor callbacks only index rows), and they form one
``NonlinearFactorGraph`` in which each epoch is a separate connected component: one ``linearize``, one
multifrontal elimination, whose Bayes tree gives both the step and the marginal covariances.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..factors.pseudorange import PseudorangeBlock, clock_key, position_key
from ..gnss.epoch import MeasurementTable
from ..gnss.frames import ecef_to_llh
from ..gnss.measurement import pseudorange_residual
from .inputs import estimator_records
from .integrity import ill_conditioned, normal_matrices_clocks
from .records import evaluate_records
from .solution import EpochStatus, Estimator, Solution
from .wls import (
    EpochOutputs,
    WlsSettings,
    history_checked,
    lack_status,
    singular_reason,
    solve_wls,
    validated_solution,
    with_status,
)

__all__ = ["GraphOptimizer", "GraphSettings", "GraphStart", "RobustKernel", "solve_graph"]

FloatArray = npt.NDArray[np.float64]


class GraphOptimizer(enum.Enum):
    """How each frozen graph is optimised."""

    GAUSS_NEWTON = "gauss-newton"
    """One GTSAM Gauss-Newton step per freeze (linearise, eliminate, update): WLS's iteration."""
    LEVENBERG_MARQUARDT = "levenberg-marquardt"
    """``gtsam.LevenbergMarquardtOptimizer`` to its own convergence on each frozen graph. It accepts a step only
    when the cost decreases, which round-off hides within ~1e-5 m of the optimum: use it for robustness far from
    the solution, not for exactness."""


class GraphStart(enum.Enum):
    """Initial estimate of each epoch's iteration."""

    WLS = "wls"
    """The epoch's WLS solution (same settings, exclusions, offsets and extra variances): the same equations,
    so the first Gauss-Newton step is ~kappa tol_m (kappa: the contraction factor, see ``tol_m``) and one
    iteration usually meets the stopping rule. Epochs WLS did not solve start as ``PREVIOUS``."""
    PREVIOUS = "previous"
    """The last graph solution before the batch, extrapolated (see ``batch_epochs``, ``extrapolate_s``)."""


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

ESTIMATOR_NAMES: dict[RobustKernel, Estimator] = {
    RobustKernel.NONE: Estimator.FG,
    RobustKernel.HUBER: Estimator.FG_HUBER,
    RobustKernel.CAUCHY: Estimator.FG_CAUCHY,
    RobustKernel.DCS: Estimator.FG_DCS,
    RobustKernel.GEMAN_MCCLURE: Estimator.FG_GM,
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
    linearly by a factor kappa ~ 1e-3 (the frozen troposphere depends on height), so x_{k+1} is within
    ~kappa tol_m of the fixed point; round-off in 2e7 m pseudoranges makes steps below ~3e-8 m unreachable."""
    robust_tol_m: float = 1e-3
    """The same stopping rule for the robust (IRLS) iterations, which converge only linearly [m]."""
    max_iter: int = 100
    """Freezes (iterations) per epoch at most; an epoch not converged by then is ``diverged``."""
    robust_start_m: float = 1.0
    """Robust kernels are switched on once a plain step has ``|dx| < robust_start_m`` [m]."""
    start: GraphStart = GraphStart.WLS
    """Initial estimate of each epoch (the fixed point does not depend on it, the iteration count does)."""
    batch_epochs: int = 16
    """Epochs iterated in lockstep (one graph, one elimination per iteration); with ``PREVIOUS`` starts they
    are warm-started from the last solution before the batch (1: strict previous-epoch start)."""
    extrapolate_s: float = 3.0
    """Start from the last two solutions extrapolated at constant rate (position and clocks) when they are at
    most this far apart in time [s] and the epoch at most this far after them (0: the last solution as is)."""
    lm_max_iter: int = 20
    """Levenberg-Marquardt iterations per frozen graph at most (``LEVENBERG_MARQUARDT`` only)."""

    def __post_init__(self) -> None:
        if not isinstance(self.optimizer, GraphOptimizer):
            raise ConfigError(f"optimizer must be a GraphOptimizer, got {self.optimizer!r}")
        if not isinstance(self.start, GraphStart):
            raise ConfigError(f"start must be a GraphStart, got {self.start!r}")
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
    def estimator_name(self) -> Estimator:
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
    estimator: Estimator | None = None,
) -> Solution:
    """Per-epoch factor-graph solutions of every epoch of ``table`` (same rules and output as ``solve_wls``).

    ``exclude`` (M,) records to leave out; ``pr_offset_m`` (M,) subtracted from the pseudoranges (e.g.
    estimated NLOS delays); ``var_extra_m2`` (M,) added to the variances; ``estimator`` overrides the method
    name (default :attr:`GraphSettings.estimator_name`). With ``settings.start = GraphStart.WLS`` the WLS
    solutions of the same inputs are computed first, as starts; ``Solution.n_iter`` counts graph iterations.
    """
    import gtsam

    ws = settings.wls
    systems = tuple(ws.systems)
    k_sys = len(systems)
    nx = 3 + k_sys
    n_ep = table.n_epochs
    m = table.sat.shape[0]
    ep = table.epoch_index
    # WLS of the same inputs: the starts (GraphStart.WLS) and the records its integrity tests left out (a
    # pseudorange no geometry allows, a gross error), which the graph leaves out too, so that both agree.
    wls_sol = solve_wls(
        table, iono_gps, ws, iono_bds=iono_bds, exclude=exclude, pr_offset_m=pr_offset_m,
        var_extra_m2=var_extra_m2,
    )  # fmt: skip
    wls_reason = np.full(m, "", dtype="<U96") if wls_sol.record_reason is None else wls_sol.record_reason
    left_out = wls_reason != ""
    exclude_all = left_out if exclude is None else np.asarray(exclude, dtype=bool) | left_out
    inputs = estimator_records(table, ws, exclude_all, pr_offset_m)
    sys_col, base_ok, own_reason = inputs.sys_col, inputs.usable, inputs.screen_reason
    pr, p_sv, dts, var_eph = inputs.pr_m, inputs.p_sv_ecef_m, inputs.dt_sv_s, inputs.var_eph_m2
    var_add = None if var_extra_m2 is None else np.nan_to_num(var_extra_m2, nan=0.0)
    tow_rec = table.tow_s[ep]

    n_base = np.bincount(ep[base_ok], minlength=n_ep)
    no_meas = n_base == 0
    out = EpochOutputs.empty(n_ep, m, nx, k_sys, n_base)
    out.record_reason[:] = np.where(left_out, wls_reason, own_reason)
    status, reason, n_iter, cov, x_out, chi2 = out.status, out.reason, out.n_iter, out.cov, out.x, out.chi2
    n_used_out, present_out, used_out, res_out = out.n_used, out.present, out.used, out.res
    el_out, az_out, var_out = out.el, out.az, out.var

    robust = settings.kernel is not RobustKernel.NONE
    m_est: Any = m_estimator(settings.kernel, settings.kernel_value) if robust else None
    lm_params = None
    if settings.optimizer is GraphOptimizer.LEVENBERG_MARQUARDT:
        lm_params = gtsam.LevenbergMarquardtParams()
        lm_params.setMaxIterations(settings.lm_max_iter)
        lm_params.setRelativeErrorTol(1e-14)
        lm_params.setAbsoluteErrorTol(1e-14)
        lm_params.setErrorTol(0.0)
    tol = settings.tol_m
    robust_tol = settings.robust_tol_m
    last_x: FloatArray | None = None
    prev_x: FloatArray | None = None
    t_ep = table.week.astype(np.float64) * 604800.0 + table.tow_s
    last_t = prev_t = 0.0

    x0_wls = _wls_start(wls_sol, k_sys) if settings.start is GraphStart.WLS else None

    b_ep = settings.batch_epochs
    clk = [[clock_key(s, g) for s in systems] for g in range(b_ep)]
    keys = _BatchKeys(
        pos=[position_key(g) for g in range(b_ep)], clk=clk, clk_array=np.array(clk, dtype=np.int64)
    )
    for c0 in range(0, n_ep, b_ep):
        c1 = min(c0 + b_ep, n_ep)
        n_b = c1 - c0
        active = ~no_meas[c0:c1]
        if not np.any(active):
            continue
        x = np.zeros((n_b, nx))
        cold = np.full(n_b, last_x is None)  # RTKLIB's cold start: no atmosphere in the first iteration
        if last_x is not None:
            x[:] = last_x
            lead = t_ep[c0:c1] - last_t
            if prev_x is not None and 0.0 < last_t - prev_t <= settings.extrapolate_s:
                near = lead <= settings.extrapolate_s
                rate = (last_x - prev_x) / (last_t - prev_t)
                x[near] += lead[near, None] * rate
        if x0_wls is not None:
            has_wls = np.isfinite(x0_wls[c0:c1, 0])
            x[has_wls] = x0_wls[c0:c1][has_wls]
            cold &= ~has_wls
        robust_on = np.zeros(n_b, dtype=bool)
        r0, r1 = int(table.epoch_start[c0]), int(table.epoch_start[c1])
        for it in range(settings.max_iter):
            if not np.any(active):
                break
            rec = r0 + np.flatnonzero(active[ep[r0:r1] - c0] & base_ok[r0:r1])
            e_loc = ep[rec] - c0
            llh = np.zeros((n_b, 3))
            llh[active] = ecef_to_llh(x[active, :3])
            with_atm = (~cold | (it > 0) | ws.atmosphere_first_iteration)[e_loc]
            el, az, delay, var = _evaluate(
                table, ws, rec, x[e_loc, :3], llh[e_loc], with_atm, iono_gps, iono_bds, p_sv, tow_rec, var_eph
            )
            use = el >= ws.elev_mask_rad
            rec, e_loc = rec[use], e_loc[use]
            el, az, delay, var = el[use], az[use], delay[use], var[use]
            if var_add is not None:
                var = var + var_add[rec]
            scol = sys_col[rec]
            n_used = np.bincount(e_loc, minlength=n_b)
            present = np.zeros((n_b, k_sys), dtype=bool)
            present[e_loc, scol] = True
            k_present = present.sum(axis=1)
            lack = active & (n_used < 3 + k_present)
            if np.any(lack):
                li = np.flatnonzero(lack)
                lack_status(status, reason, c0 + li, n_used[li], k_present[li], llh[li, 2], it)
            active &= ~lack
            act = np.flatnonzero(active)
            if act.size == 0:
                break
            keep = active[e_loc]
            rec, e_loc, scol = rec[keep], e_loc[keep], scol[keep]
            el, az, delay, var = el[keep], az[keep], delay[keep], var[keep]
            # The conditioning rule WLS applies, on the same normal matrix, before GTSAM sees the graph.
            sing = _ill_conditioned(x, act, e_loc, rec, scol, present, pr, p_sv, dts, delay, var, nx, k_sys)
            if np.any(sing[0]):
                for g, rc in zip(np.flatnonzero(sing[0]).tolist(), sing[1][sing[0]].tolist(), strict=True):
                    status[c0 + act[g]] = EpochStatus.SINGULAR.value
                    reason[c0 + act[g]] = singular_reason(rc)
                    active[act[g]] = False
                act = np.flatnonzero(active)
                if act.size == 0:
                    break
                keep = active[e_loc]
                rec, e_loc, scol = rec[keep], e_loc[keep], scol[keep]
                el, az, delay, var = el[keep], az[keep], delay[keep], var[keep]
            # One block, one graph and one elimination for all active epochs of the batch (each epoch its own
            # connected component); the measurement equation is evaluated once for all of them.
            grp = np.searchsorted(act, e_loc)
            block = PseudorangeBlock(pr[rec], p_sv[rec], dts[rec], delay, group=grp)
            noises = _noise_models(gtsam, np.sqrt(var), robust_on[e_loc] if robust else None, m_est)
            # Keys by group: the g-th active epoch is x_g, g_g, c_g, ... in this freeze's graph.
            factors = block.factors(keys.pos[: act.size], keys.clk_array[grp, scol].tolist(), noises)
            x_act = x[act]
            block.at(x_act[:, :3])
            sys_of = [[j for j, on in enumerate(row) if on] for row in present[act].tolist()]
            if lm_params is None:
                step = _gauss_newton_step(gtsam, factors, block.bounds, x_act, sys_of, keys)
            else:
                step = _levenberg_marquardt(gtsam, factors, block.bounds, x_act, sys_of, keys, lm_params)
            for g in np.flatnonzero(step.singular).tolist():
                status[c0 + act[g]] = EpochStatus.SINGULAR.value
                reason[c0 + act[g]] = "singular linear system (indeterminate graph)"
                active[act[g]] = False
            solved = np.flatnonzero(~step.singular)
            ia = act[solved]
            dx_norm = np.linalg.norm(step.x_new[solved] - x_act[solved], axis=1)
            n_iter[c0 + ia] = it + 1
            x[ia] = step.x_new[solved]
            if robust:
                was_robust = robust_on[ia]
                robust_on[ia[~was_robust & (dx_norm < settings.robust_start_m)]] = True
                conv = solved[was_robust & (dx_norm < robust_tol)]
            else:
                conv = solved[dx_norm < tol]
            if conv.size == 0:
                continue
            # Converged: covariance and residuals at the last linearisation point (as WLS).
            done: list[int] = []
            for g in conv.tolist():
                try:
                    cov[c0 + act[g]] = step.covariance(g)
                    done.append(g)
                except RuntimeError:
                    status[c0 + act[g]] = EpochStatus.SINGULAR.value
                    reason[c0 + act[g]] = "singular marginal covariance"
                    active[act[g]] = False
            if not done:
                continue
            x_res = step.x_residual
            res_all = block.residual_m(x_res[:, :3], x_res[grp, 3 + scol])
            done_g = np.zeros(act.size, dtype=bool)
            done_g[done] = True
            rows = done_g[grp]
            rr, res = rec[rows], res_all[rows]
            ie = act[done]
            e_glob = c0 + ie
            x_out[e_glob] = x[ie]
            n_used_out[e_glob] = np.diff(block.bounds)[done]
            present_out[e_glob] = present[ie]
            used_out[rr] = True
            res_out[rr] = res
            el_out[rr] = el[rows]
            az_out[rr] = az[rows]
            var_out[rr] = var[rows]
            chi2[e_glob] = np.bincount(grp[rows], weights=res * res / var[rows], minlength=act.size)[done]
            status[e_glob] = EpochStatus.OK.value
            active[ie] = False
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

    sol = validated_solution(estimator or settings.estimator_name, table, ws, out)
    # WLS's verdicts on the same inputs hold for the graph (the same fixed point): its suspect epochs are
    # suspect here too, then the graph's own fixes are tested against their neighbours.
    inherit = sol.ok & (wls_sol.status == EpochStatus.SUSPECT.value)
    sol = with_status(sol, ep, inherit, EpochStatus.SUSPECT.value, wls_sol.reason)
    return history_checked(sol, ep, ws.integrity)


def _wls_start(sol: Solution, k_sys: int) -> FloatArray:
    """(E, 3 + K) WLS states as initial estimates; NaN rows where WLS has no solution (clocks of absent
    constellations 0: they are not graph variables)."""
    x0 = np.full((sol.n_epochs, 3 + k_sys), np.nan)
    ok = sol.ok
    x0[ok, :3] = sol.p_ecef_m[ok]
    x0[ok, 3:] = np.nan_to_num(sol.clock_m[ok], nan=0.0)
    return x0


def _ill_conditioned(
    x: FloatArray,
    act: npt.NDArray[np.int64],
    e_loc: npt.NDArray[np.int64],
    rec: npt.NDArray[np.int64],
    scol: npt.NDArray[np.int64],
    present: npt.NDArray[np.bool_],
    pr: FloatArray,
    p_sv: FloatArray,
    dts: FloatArray,
    delay: FloatArray,
    var: FloatArray,
    nx: int,
    k_sys: int,
) -> tuple[npt.NDArray[np.bool_], FloatArray]:
    """``(singular (G,), rcond (G,))`` of the G active epochs ``act`` of a batch at their states ``x``: WLS's
    normal matrix (same Jacobian, weights and absent-clock pseudo-observations) under the one rule
    :func:`~skyfactor.estimation.integrity.well_conditioned`."""
    grp = np.searchsorted(act, e_loc)
    _, j_pos = pseudorange_residual(pr[rec], x[e_loc, :3], x[e_loc, 3 + scol], p_sv[rec], dts[rec], delay)
    nmat, _ = normal_matrices_clocks(j_pos, scol, k_sys, 1.0 / var, grp, act.size)
    absent = ~present[act]
    for j in range(k_sys):
        nmat[absent[:, j], 3 + j, 3 + j] = 1.0 / 0.01
    return ill_conditioned(nmat)


def _evaluate(
    table: MeasurementTable,
    ws: WlsSettings,
    rec: npt.NDArray[np.int64],
    p_rx_ecef_m: FloatArray,
    llh_rx: FloatArray,
    with_atmosphere: npt.NDArray[np.bool_],
    iono_gps: FloatArray | None,
    iono_bds: FloatArray | None,
    p_sv: FloatArray,
    tow_rec: FloatArray,
    var_eph: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(el, az, delay, var)`` of records ``rec`` at their receiver positions (:func:`evaluate_records`).

    ``with_atmosphere`` (per record) is false for the first iteration of a cold start; a batch that mixes
    cold and warm epochs is evaluated in two calls.
    """

    def run(sel: npt.NDArray[np.int64] | slice, atm: bool) -> Any:
        r = rec[sel]
        return evaluate_records(
            p_rx_ecef_m[sel],
            p_sv[r],
            tow_rec[r],
            table.system[r],
            table.freq_hz[r],
            table.cn0_dbhz[r],
            var_eph[r],
            iono_gps=iono_gps,
            iono_bds=iono_bds,
            atmosphere=ws.atmosphere,
            weighting=ws.weighting,
            with_atmosphere=atm,
            llh_rx=llh_rx[sel],
        )

    if with_atmosphere.all() or not with_atmosphere.any():
        ev = run(slice(None), bool(with_atmosphere.all()))
        return ev.el_rad, ev.az_rad, ev.atmos_delay_m, ev.var_m2
    el, az, delay, var = (np.empty(rec.size) for _ in range(4))
    for atm in (False, True):
        sel = np.flatnonzero(with_atmosphere == atm)
        ev = run(sel, atm)
        el[sel], az[sel], delay[sel], var[sel] = ev.el_rad, ev.az_rad, ev.atmos_delay_m, ev.var_m2
    return el, az, delay, var


@dataclass(frozen=True)
class _BatchKeys:
    """GTSAM keys of the (at most B) epochs of one freeze's graph, by group (the g-th active epoch)."""

    pos: list[int]
    """(B,) position key of each group."""
    clk: list[list[int]]
    """(B, K) clock key of each group and constellation (column of ``WlsSettings.systems``)."""
    clk_array: npt.NDArray[np.int64]
    """``clk`` as an array, for gathering one key per record."""


@dataclass(frozen=True)
class _Step:
    """The outcome of one freeze for the G active epochs of a batch."""

    x_new: FloatArray
    """(G, 3 + K) new state of each epoch (rows of singular epochs are meaningless)."""
    singular: npt.NDArray[np.bool_]
    """(G,) epochs whose linear system could not be solved."""
    x_residual: FloatArray
    """(G, 3 + K) state the residuals and the covariance refer to (GN: the linearisation point)."""
    covariance: Callable[[int], FloatArray]
    """Marginal covariance (3, 3) of the position of epoch ``g`` [m^2] (GTSAM's, from the same graph)."""


def _noise_models(
    gtsam: Any, sigma_m: FloatArray, robust_row: npt.NDArray[np.bool_] | None, m_est: Any
) -> list[Any]:
    """1-D Gaussian noise models with ``sigma_m``, wrapped in ``noiseModel.Robust`` where ``robust_row``."""
    isotropic = gtsam.noiseModel.Isotropic.Sigma
    if robust_row is None or not robust_row.any():
        return [isotropic(1, s) for s in sigma_m.tolist()]
    robust_create = gtsam.noiseModel.Robust.Create
    return [
        robust_create(m_est, isotropic(1, s)) if r else isotropic(1, s)
        for s, r in zip(sigma_m.tolist(), robust_row.tolist(), strict=True)
    ]


def _insert_state(values: Any, keys: _BatchKeys, g: int, x: FloatArray, sys_cols: list[int]) -> None:
    """Insert group ``g``'s position and the clocks of the constellation columns ``sys_cols`` from ``x``."""
    values.insertPoint3(keys.pos[g], x[:3])
    for j in sys_cols:
        values.insert(keys.clk[g][j], x[3 + j : 4 + j])


def _gauss_newton_step(
    gtsam: Any,
    factors: list[Any],
    bounds: list[int],
    x_act: FloatArray,
    sys_of: list[list[int]],
    keys: _BatchKeys,
) -> _Step:
    """One Gauss-Newton step of every epoch: linearise all factors at ``x_act``, eliminate once, update.

    The epochs are disconnected components of one graph, so one GTSAM elimination solves each epoch's normal
    equations; if it fails (an indeterminate epoch), each epoch is eliminated alone to find which. The Bayes
    tree of the step also gives the marginal covariance (``GaussianBayesTree.marginalCovariance``, what
    ``gtsam.Marginals`` computes from the same linearisation).
    """
    n_g = x_act.shape[0]
    graph = gtsam.NonlinearFactorGraph()
    for f in factors:
        graph.add(f)
    values = gtsam.Values()
    for g in range(n_g):
        _insert_state(values, keys, g, x_act[g], sys_of[g])
    gfg = graph.linearize(values)
    solved: list[tuple[Any, Any] | None]  # (Bayes tree, delta) holding each group's variables
    try:
        tree = gfg.eliminateMultifrontal()
        solved = [(tree, tree.optimize())] * n_g
    except RuntimeError:
        solved = [_eliminate_alone(gtsam, gfg, bounds[g], bounds[g + 1]) for g in range(n_g)]
    x_new = x_act.copy()
    singular = np.array([s is None for s in solved], dtype=bool)
    for g, sol in enumerate(solved):
        if sol is None:
            continue
        delta = sol[1]
        x_new[g, :3] += delta.at(keys.pos[g])
        for j in sys_of[g]:
            x_new[g, 3 + j] += delta.at(keys.clk[g][j])[0]

    def covariance(g: int) -> FloatArray:
        sol = solved[g]
        assert sol is not None, "no covariance of a singular epoch"
        return np.asarray(sol[0].marginalCovariance(keys.pos[g]))

    return _Step(x_new=x_new, singular=singular, x_residual=x_act, covariance=covariance)


def _eliminate_alone(gtsam: Any, gfg: Any, a: int, b: int) -> tuple[Any, Any] | None:
    """(Bayes tree, delta) of the linear factors ``a:b`` of ``gfg`` (one epoch) alone; ``None`` if singular."""
    sub = gtsam.GaussianFactorGraph()
    for k in range(a, b):
        sub.push_back(gfg.at(k))
    try:
        tree = sub.eliminateMultifrontal()
        return tree, tree.optimize()
    except RuntimeError:
        return None


def _levenberg_marquardt(
    gtsam: Any,
    factors: list[Any],
    bounds: list[int],
    x_act: FloatArray,
    sys_of: list[list[int]],
    keys: _BatchKeys,
    params: Any,
) -> _Step:
    """``gtsam.LevenbergMarquardtOptimizer`` on each epoch's graph (LM's step acceptance is per epoch)."""
    n_g = x_act.shape[0]
    x_new = x_act.copy()
    singular = np.zeros(n_g, dtype=bool)
    graphs: list[Any] = []
    for g in range(n_g):
        graph = gtsam.NonlinearFactorGraph()
        for f in factors[bounds[g] : bounds[g + 1]]:
            graph.add(f)
        graphs.append(graph)
        values = gtsam.Values()
        _insert_state(values, keys, g, x_act[g], sys_of[g])
        try:
            result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
        except RuntimeError:
            singular[g] = True
            continue
        x_new[g, :3] = result.atPoint3(keys.pos[g])
        for j in sys_of[g]:
            x_new[g, 3 + j] = result.atVector(keys.clk[g][j])[0]

    def covariance(g: int) -> FloatArray:
        fin = gtsam.Values()
        _insert_state(fin, keys, g, x_new[g], sys_of[g])
        return np.asarray(gtsam.Marginals(graphs[g], fin).marginalCovariance(keys.pos[g]))

    return _Step(x_new=x_new, singular=singular, x_residual=x_new, covariance=covariance)
