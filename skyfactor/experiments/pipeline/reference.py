"""The pipeline's first two stages: load a recording and compute the reference positions.

``load_inputs`` reads the RINEX files into a :class:`~skyfactor.gnss.epoch.MeasurementTable` and matches the
truth and the signal truth to its epochs and records; ``reference_solution`` is plain WLS, whose positions
(filled forward over unsolved epochs) give each epoch's satellite directions (:func:`record_el_az`) and the
records in view (:func:`records_in_view`). ``skyfactor run`` and ``skyfactor visibility`` share both stages.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ...estimation.solution import Estimator, Solution
from ...estimation.wls import WlsSettings, solve_wls
from ...gnss.epoch import MeasurementTable
from ...gnss.frames import el_az_records

if TYPE_CHECKING:
    from ...gnss.navdata import NavData
    from ..datasets import DatasetConfig

__all__ = ["Inputs", "load_inputs", "record_el_az", "records_in_view", "reference_solution"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Inputs:
    """A loaded recording: its measurement records, navigation data and truth matched to them."""

    table: MeasurementTable
    """The measurement records (E epochs, M records)."""
    nav: NavData
    """Ephemerides and the ionosphere coefficients."""
    truth_ecef_m: FloatArray
    """(E, 3) truth positions (NaN where none)."""
    has_truth: BoolArray
    """(E,) epochs with a truth position."""
    signal_class: npt.NDArray[np.str_] | None
    """(M,) true class of each record ('los', 'nlos', 'blocked', '' none), None without signal truth."""
    signal_nlos_excess_m: FloatArray | None
    """(M,) true extra delay of each record [m], None without signal truth."""
    warnings: tuple[str, ...] = ()
    """Problems of the files (RINEX warnings, truth that matches no epoch)."""


def load_inputs(config: DatasetConfig, ws: WlsSettings, *, position_truth: bool = True) -> Inputs:
    """The RINEX records of ``ws.systems`` with the truth (``position_truth``) and the signal truth, if any."""
    from ..datasets import read_signal_truth, read_truth
    from ..spp import load_rinex

    if config.gnss.source == "bag":  # [gnss] source = "bag": ublox_msgs/RxmRAWX messages
        from ..datasets.bag_gnss import load_bag_gnss

        obs, nav, table = load_bag_gnss(config, ws.systems)
    else:
        obs, nav, table = load_rinex(config.obs, config.nav, ws.systems, max_prn=config.max_prn or None)
    warnings = [str(w) for w in (*getattr(obs, "warnings", ()), *getattr(nav, "warnings", ()))]
    e = table.n_epochs
    truth_ecef = np.full((e, 3), np.nan)
    has_truth = np.zeros(e, dtype=bool)
    signal_class = signal_nlos_excess = None
    if config.truth is not None:
        if position_truth:
            truth = read_truth(config.truth)
            truth_ecef, has_truth = truth.at_epochs(table.week, table.tow_s)
            if not np.any(has_truth):
                warnings.append(
                    f"{truth.source}: no truth sample within {config.truth.tolerance_s:g} s of any epoch; "
                    "check the time span and the time scale (GPST expected)"
                )
        if config.truth.signals is not None:
            sig = read_signal_truth(config.truth.signals)
            signal_class, signal_nlos_excess = sig.for_records(
                table.week, table.tow_s, table.epoch_index, table.sat, config.truth.tolerance_s
            )
    return Inputs(table, nav, truth_ecef, has_truth, signal_class, signal_nlos_excess, tuple(warnings))


def reference_solution(inputs: Inputs, ws: WlsSettings) -> Solution:
    """Plain WLS (method ``wls``): the reference the perception computes satellite directions from."""
    nav = inputs.nav
    return solve_wls(inputs.table, nav.iono_gps, ws, iono_bds=nav.iono_bds, estimator=Estimator.WLS)


def record_el_az(table: MeasurementTable, p_rx_ecef_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Elevation and azimuth [rad] of every record seen from its epoch's receiver position ``(E, 3)``.

    NaN where the receiver or the satellite position is not finite. Vectorised over all records.
    """
    m = table.sat.shape[0]
    el = np.full(m, np.nan)
    az = np.full(m, np.nan)
    p_rx = p_rx_ecef_m[table.epoch_index]
    ok = np.all(np.isfinite(p_rx), axis=1) & np.all(np.isfinite(table.p_sv_ecef_m), axis=1)
    ok &= np.einsum("ij,ij->i", np.nan_to_num(p_rx), np.nan_to_num(p_rx)) > 1.0
    if np.any(ok):
        el[ok], az[ok] = el_az_records(p_rx[ok], table.p_sv_ecef_m[ok])
    return el, az


def records_in_view(table: MeasurementTable, el_rad: FloatArray, ws: WlsSettings) -> BoolArray:
    """(M,) usable records of ``ws.systems`` at or above ``ws.elev_mask_rad`` (NaN elevations are not)."""
    return np.asarray(
        table.sv_ok
        & np.isin(table.system, list(ws.systems))
        & np.isfinite(el_rad)
        & (np.nan_to_num(el_rad, nan=-1.0) >= ws.elev_mask_rad)
    )
