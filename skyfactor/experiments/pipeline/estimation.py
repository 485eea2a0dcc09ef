"""The estimation stage: one method's solution from the measurement table and the perception.

How each method uses the perception (:func:`skyfactor.estimation.nlos.corrected_nlos` for every method that
corrects NLOS records, so they cannot disagree):

- ``wls-ne``: records classified NLOS are excluded;
- FOLIAGE records (every method that reads the camera: ``wls-ne``, ``wls-nc``, ``fg-nc``, ``window``): used as
  LOS with the inflated variance of :func:`skyfactor.factors.noise.foliage_variance_m2`;
- ``wls-nc``: NLOS records with a reflection delay are corrected, ``P - delay``; NLOS without a reflector are
  kept as they are (:attr:`~skyfactor.estimation.nlos.UncorrectedNlos.KEEP`) or excluded (``EXCLUDE``),
  ``PipelineSettings.nc_uncorrected``;
- ``fg-nc``: the per-epoch graph with the same corrections and the inflated variance of
  :func:`skyfactor.factors.noise.nlos_variance_m2` (``PipelineSettings.nlos_noise``); NLOS without a
  reflector are kept uncorrected with the variance ``uncorrected_nlos_sigma_m^2`` added;
- ``window``: the sliding-window smoother (:func:`skyfactor.estimation.window.run_window`) with what the
  recording has: the AHRS heading per epoch and, when the camera classified, the camera's classes with the
  LiDAR delays (corrected NLOS with the inflated noise; NLOS without a delay left out). It is never dropped for
  a missing sensor: it runs reduced (GNSS only at the least) and its note says which inputs it used.

Methods that need a camera (``wls-ne``) or a camera and a LiDAR (``wls-nc``, ``fg-nc``) are not applicable
(every epoch ``NOT_APPLICABLE``, with the reason) when the recording has no such sensor.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ...errors import ConfigError
from ...estimation.nlos import (
    NlosCorrection,
    UncorrectedNlos,
    corrected_nlos,
    exclusion_keeping_redundancy,
    foliage_extra_variance_m2,
)
from ...estimation.solution import EpochStatus, Estimator, Solution
from ...estimation.wls import WlsSettings, solve_wls
from ...gnss.epoch import MeasurementTable
from ...perception.classes import Visibility
from .settings import NEEDS_CAMERA, NEEDS_LIDAR, PipelineSettings
from .types import Perception

if TYPE_CHECKING:
    from ...estimation.graph import RobustKernel
    from ...estimation.window import HeadingInput, PerceptionInput, WindowSettings
    from ...gnss.navdata import NavData

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "nlos_correction",
    "not_applicable_solution",
    "solve_method",
    "window_inputs",
    "window_settings",
]


def not_applicable_solution(
    table: MeasurementTable, method: Estimator, systems: Sequence[str], reason: str
) -> Solution:
    """A solution whose every epoch is ``NOT_APPLICABLE`` with ``reason``."""
    e, m, k = table.n_epochs, table.sat.shape[0], len(systems)
    return Solution(
        estimator=method,
        systems=tuple(systems),
        week=table.week.copy(),
        tow_s=table.tow_s.copy(),
        status=np.full(e, EpochStatus.NOT_APPLICABLE.value, dtype="<U16"),
        reason=np.full(e, reason[:64], dtype="<U64"),
        p_ecef_m=np.full((e, 3), np.nan),
        clock_m=np.full((e, k), np.nan),
        cov_ecef_m2=np.full((e, 3, 3), np.nan),
        n_sats=np.zeros(e, dtype=np.int64),
        dops=np.full((e, 4), np.nan),
        chi2=np.full(e, np.nan),
        chi2_threshold=np.full(e, np.nan),
        n_iter=np.zeros(e, dtype=np.int64),
        residual_m=np.full(m, np.nan),
        used=np.zeros(m, dtype=bool),
        el_rad=np.full(m, np.nan),
        az_rad=np.full(m, np.nan),
        var_m2=np.full(m, np.nan),
    )


def nlos_correction(
    method: Estimator, perception: Perception, settings: PipelineSettings, reference: Solution | None
) -> NlosCorrection:
    """What ``wls-nc`` or ``fg-nc`` does with the perception's NLOS records (:func:`corrected_nlos`).

    ``fg-nc`` keeps the uncorrected ones with ``uncorrected_nlos_sigma_m`` and inflates the corrected ones from
    the reference WLS's variances; ``wls-nc`` follows ``settings.nc_uncorrected`` (its weights stay WLS's).
    """
    m = perception.cls.shape[0]
    fg = method is Estimator.FG_NC
    var_wls = reference.var_m2 if reference is not None else np.full(m, np.nan)
    return corrected_nlos(
        perception.cls,
        perception.confidence,
        perception.reflection_delay_m,
        perception.delay_spread_m,
        var_wls,
        uncorrected=UncorrectedNlos.KEEP if fg else settings.nc_uncorrected,
        uncorrected_sigma_m=settings.uncorrected_nlos_sigma_m if fg else 0.0,
        noise=settings.nlos_noise,
    )


def _graph(
    table: MeasurementTable,
    nav: NavData,
    ws: WlsSettings,
    kernel: RobustKernel,
    method: Estimator,
    corr: NlosCorrection | None = None,
) -> Solution:
    from ...estimation.graph import GraphSettings, solve_graph

    gs = GraphSettings(wls=ws, kernel=kernel)
    if corr is None:
        return solve_graph(table, nav.iono_gps, gs, iono_bds=nav.iono_bds, estimator=method)
    return solve_graph(
        table, nav.iono_gps, gs, iono_bds=nav.iono_bds, estimator=method,
        pr_offset_m=corr.pr_offset_m, var_extra_m2=corr.var_extra_m2,
    )  # fmt: skip


def _fde(table: MeasurementTable, nav: NavData, ws: WlsSettings) -> Solution:
    from ...estimation.raim import FdeSettings, solve_wls_fde

    return solve_wls_fde(
        table, nav.iono_gps, FdeSettings(wls=ws), iono_bds=nav.iono_bds, estimator=Estimator.WLS_FDE
    )


def window_settings(settings: PipelineSettings, ws: WlsSettings) -> WindowSettings:
    """The settings ``window`` runs with.

    ``settings.window`` when given, else :class:`~skyfactor.estimation.window.WindowSettings`' defaults with
    the pipeline's measurement model ``ws`` (systems, masks, atmosphere) but the window's own weighting (C/N0 +
    elevation, which its defaults were tuned with: the same as ``skyfactor spp --estimator window --weighting
    cn0-elevation``) and the pipeline's ``nlos_noise``. The systems are always ``ws.systems`` (the measurement
    table's clock columns).
    """
    from ...estimation.window import WindowSettings

    if settings.window is None:
        base = WindowSettings()
        return replace(base, wls=replace(ws, weighting=base.wls.weighting), nlos_noise=settings.nlos_noise)
    return replace(settings.window, wls=replace(settings.window.wls, systems=tuple(ws.systems)))


def window_inputs(
    table: MeasurementTable, perception: Perception
) -> tuple[HeadingInput | None, PerceptionInput | None]:
    """The sensor inputs of ``window`` from the perception stage (None where the recording has none).

    Heading: the AHRS heading per epoch and its sigma (NaN where missing), None when no epoch has one.
    Perception: when the camera classified, its classes and confidences with the LiDAR delays (NaN where none:
    the window leaves those NLOS records out) and the candidates' spread (the ``s_d`` of the NLOS noise
    model, as ``fg-nc`` uses it).
    """
    from ...estimation.window import HeadingInput, PerceptionInput

    heading = None
    h, hs = perception.heading_rad, perception.heading_sigma_rad
    if h is not None and hs is not None and h.shape == (table.n_epochs,) and np.any(np.isfinite(h)):
        heading = HeadingInput(heading_rad=h, sigma_rad=np.where(np.isfinite(h), hs, np.nan))
    pin = None
    if perception.camera:
        pin = PerceptionInput(
            cls=perception.cls,
            confidence=perception.confidence,
            reflection_delay_m=perception.reflection_delay_m,
            delay_spread_m=perception.delay_spread_m,
        )
    return heading, pin


def _solve_window(
    table: MeasurementTable, nav: NavData, ws: WlsSettings, perception: Perception, settings: PipelineSettings
) -> tuple[Solution, str]:
    """``window`` with every input the recording has, and a note that says which ones it used."""
    from ...estimation.window import run_window

    wset = window_settings(settings, ws)
    heading, pin = window_inputs(table, perception)
    res = run_window(table, nav.iono_gps, wset, iono_bds=nav.iono_bds, heading=heading, perception=pin)
    sol = res.solution
    gnss = ["pseudorange"]
    n_dop = int(np.sum(sol.used & np.isfinite(table.dop_hz)))
    if not wset.doppler:
        gnss.append("no Doppler (off in the settings)")
    elif n_dop == 0:
        gnss.append("no Doppler (none in the observations)")
    else:
        gnss.append("Doppler")
    gnss.append("motion")
    parts = [" + ".join(gnss)]
    if heading is None:
        parts.append(perception.heading_note or "no AHRS heading")
    else:
        parts.append(
            f"heading factor on {int(res.heading_used.sum())} epochs (off below {wset.heading_min_speed_mps:g} "
            f"m/s): {perception.heading_note}"
        )
    if pin is None:
        parts.append(f"no camera: {perception.camera_reason}")
    else:
        nlos = perception.in_view & (perception.cls == Visibility.NLOS)
        n_corr = int(np.sum(nlos & np.isfinite(perception.reflection_delay_m)))
        lidar = "" if perception.lidar else f" (no LiDAR: {perception.lidar_reason})"
        parts.append(
            f"camera: {int(nlos.sum())} NLOS records, {n_corr} corrected by LiDAR delays, "
            f"{int(nlos.sum()) - n_corr} without a delay left out{lidar}"
        )
    mode = "GNSS only" if heading is None and pin is None else "with sensors"
    return sol, f"{mode}: " + "; ".join(parts)


def solve_method(
    method: Estimator,
    table: MeasurementTable,
    nav: NavData,
    ws: WlsSettings,
    perception: Perception,
    reference: Solution | None,
    settings: PipelineSettings = PipelineSettings(),
) -> tuple[Solution, str, str]:
    """The solution of one method, '' and its note (or a not-applicable solution, the reason and '').

    ``window`` always applies (it runs with whatever inputs there are); its note says which it used. ``ins``
    needs the bag's IMU: it runs through :func:`.ins.solve_ins_method`.
    """
    if method is Estimator.WINDOW:
        try:
            sol, note = _solve_window(table, nav, ws, perception, settings)
        except ImportError as exc:
            why = f"estimator not available: {exc}"
            return not_applicable_solution(table, method, ws.systems, why), why, ""
        return sol, "", note
    sol, why = _solve_snapshot(method, table, nav, ws, perception, reference, settings)
    return sol, why, ""


def _solve_snapshot(
    method: Estimator,
    table: MeasurementTable,
    nav: NavData,
    ws: WlsSettings,
    perception: Perception,
    reference: Solution | None,
    settings: PipelineSettings,
) -> tuple[Solution, str]:
    """The per-epoch methods (WLS and graphs): the solution and '' (or a not-applicable one and the reason)."""
    from ...estimation.graph import RobustKernel

    if method in NEEDS_CAMERA and not perception.camera:
        why = f"needs a sky camera: {perception.camera_reason}"
        return not_applicable_solution(table, method, ws.systems, why), why
    if method in NEEDS_LIDAR and not perception.lidar:
        why = f"needs a LiDAR: {perception.lidar_reason}"
        return not_applicable_solution(table, method, ws.systems, why), why

    def wls(
        exclude: BoolArray | None = None,
        pr_offset_m: FloatArray | None = None,
        foliage: FloatArray | None = None,
    ) -> Solution:
        extra = foliage if foliage is not None and np.any(foliage > 0.0) else None  # FOLIAGE inflation only
        return solve_wls(
            table, nav.iono_gps, ws, iono_bds=nav.iono_bds, exclude=exclude, pr_offset_m=pr_offset_m,
            estimator=method, var_extra_m2=extra,
        )  # fmt: skip

    try:
        if method is Estimator.WLS:
            return (reference if reference is not None else wls()), ""
        if method is Estimator.WLS_NE:
            var_ref = reference.var_m2 if reference is not None else np.full(perception.cls.shape, np.nan)
            fol = foliage_extra_variance_m2(perception.cls, perception.confidence, var_ref)
            return wls(exclude=perception.cls == Visibility.NLOS, foliage=fol), ""
        if method is Estimator.WLS_NC:
            corr = nlos_correction(method, perception, settings, reference)
            excl = None
            if settings.nc_uncorrected is UncorrectedNlos.EXCLUDE:
                excl = corr.exclude
            elif settings.nc_uncorrected is UncorrectedNlos.EXCLUDE_IF_REDUNDANT:
                usable = reference.used if reference is not None else np.ones(table.sat.shape[0], dtype=bool)
                excl = exclusion_keeping_redundancy(
                    corr.exclude, usable, table.epoch_index, table.system, table.n_epochs
                )
            return wls(exclude=excl, pr_offset_m=corr.pr_offset_m, foliage=corr.foliage_extra_m2), ""
        if method is Estimator.FG:
            return _graph(table, nav, ws, RobustKernel.NONE, method), ""
        if method is Estimator.FG_HUBER:
            return _graph(table, nav, ws, RobustKernel.HUBER, method), ""
        if method is Estimator.FG_DCS:
            return _graph(table, nav, ws, RobustKernel.DCS, method), ""
        if method is Estimator.FG_NC:
            corr = nlos_correction(method, perception, settings, reference)
            return _graph(table, nav, ws, settings.fg_nc_kernel, method, corr), ""
        if method is Estimator.WLS_FDE:
            return _fde(table, nav, ws), ""
    except ImportError as exc:
        why = f"estimator not available: {exc}"
        return not_applicable_solution(table, method, ws.systems, why), why
    raise ConfigError(f"method {method.value!r} has no implementation")  # pragma: no cover
