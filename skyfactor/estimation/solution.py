"""The solution type every estimator returns: one record per input epoch, solved or not (structure of arrays)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["EpochStatus", "Estimator", "Solution"]

FloatArray = npt.NDArray[np.float64]


class EpochStatus(enum.Enum):
    """Outcome of one epoch. ``OK`` is a solution; every other value says why there is none."""

    OK = "ok"
    NO_MEASUREMENTS = "no_measurements"
    TOO_FEW_SATS = "too_few_sats"
    GDOP = "gdop"
    CHI2 = "chi2"
    DIVERGED = "diverged"
    SINGULAR = "singular"
    NOT_APPLICABLE = "not_applicable"
    UNREADABLE = "unreadable"
    """The input epoch could not be read (garbled, or its layout does not fit the header); the reason names
    the line. Such epochs are not in the solution arrays: outputs merge them in from the measurement table."""
    SUSPECT = "suspect"
    """A fix was computed but cannot be trusted (a gross error no exclusion cleared, or a jump inconsistent
    with the neighbouring fixes); the reason names the test. Position fields are blank, as for any non-ok."""


class Estimator(enum.StrEnum):
    """Estimator kinds, the method names of ARCHITECTURE.md (``Solution.estimator``, ``skyfactor run --methods``).

    A ``StrEnum``: members compare equal to their names and print as them, so result folders and tables
    carry the plain names.
    """

    WLS = "wls"
    """Weighted least squares, RTKLIB's single-point model."""
    WLS_NE = "wls-ne"
    """WLS with camera-NLOS satellites excluded."""
    WLS_NC = "wls-nc"
    """WLS with camera-NLOS pseudoranges corrected by the LiDAR reflection delay."""
    FG = "fg"
    """Per-epoch factor graph (Gaussian)."""
    FG_NC = "fg-nc"
    """Per-epoch graph, corrected NLOS with inflated noise."""
    FG_HUBER = "fg-huber"
    """Per-epoch graph with a Huber kernel."""
    FG_DCS = "fg-dcs"
    """Per-epoch graph with dynamic covariance scaling."""
    WLS_FDE = "wls-fde"
    """WLS with RAIM fault detection and exclusion."""
    WINDOW = "window"
    """Sliding-window graph."""
    FG_CAUCHY = "fg-cauchy"
    """Per-epoch graph with a Cauchy kernel."""
    FG_GM = "fg-gm"
    """Per-epoch graph with a Geman-McClure kernel."""
    INS = "ins"
    """GNSS/INS sliding window (IMU preintegration, GNSS factors at the antenna)."""


@dataclass(frozen=True)
class Solution:
    """Per-epoch estimates of one estimator over E epochs, and per-record diagnostics over M records.

    Position fields are NaN for epochs that were not solved; ``status`` and ``reason`` say why.
    """

    estimator: Estimator
    """Method name, e.g. ``Estimator.WLS``, ``Estimator.FG_HUBER``."""
    systems: tuple[str, ...]
    """Constellations with a clock state, in the column order of ``clock_m``."""
    week: npt.NDArray[np.int64]
    """(E,) GPS week of each input epoch."""
    tow_s: FloatArray
    """(E,) receiver epoch (GPST seconds of week) as in the input."""
    status: npt.NDArray[np.str_]
    """(E,) :class:`EpochStatus` value of each epoch."""
    reason: npt.NDArray[np.str_]
    """(E,) human-readable reason ('' when ok)."""
    p_ecef_m: FloatArray
    """(E, 3) receiver position, ECEF [m]."""
    clock_m: FloatArray
    """(E, K) receiver clock bias of each constellation in ``systems`` [m] (NaN when absent)."""
    cov_ecef_m2: FloatArray
    """(E, 3, 3) covariance of the ECEF position [m^2]."""
    n_sats: npt.NDArray[np.int64]
    """(E,) satellites used."""
    dops: FloatArray
    """(E, 4) GDOP, PDOP, HDOP, VDOP (single-clock geometry, as RTKLIB reports them)."""
    chi2: FloatArray
    """(E,) sum of squared whitened residuals."""
    chi2_threshold: FloatArray
    """(E,) chi-square threshold at the test's false-alarm rate for the epoch's degrees of freedom."""
    n_iter: npt.NDArray[np.int64]
    """(E,) iterations used."""
    residual_m: FloatArray
    """(M,) pseudorange residual of each measurement record at the solution (NaN when not used)."""
    used: npt.NDArray[np.bool_]
    """(M,) the record took part in the solution."""
    el_rad: FloatArray
    """(M,) elevation of each record at the solution [rad]."""
    az_rad: FloatArray
    """(M,) azimuth of each record at the solution [rad]."""
    var_m2: FloatArray
    """(M,) measurement variance used [m^2]."""
    record_reason: npt.NDArray[np.str_] | None = None
    """(M,) why the estimator left a usable record out (a pseudorange no geometry allows, a gross error);
    '' for the others. ``None``: no record was left out."""

    @property
    def ok(self) -> npt.NDArray[np.bool_]:
        """(E,) epochs with a solution."""
        return np.asarray(self.status == EpochStatus.OK.value)

    @property
    def n_epochs(self) -> int:
        """Number of epochs E."""
        return int(self.week.shape[0])

    @property
    def solution_tow_s(self) -> FloatArray:
        """(E,) solution time as RTKLIB prints it: receiver epoch minus the estimated receiver clock [s].

        Uses the first constellation's clock (GPS when present).
        """
        from ..gnss.constants import C_MPS

        return np.asarray(self.tow_s - np.nan_to_num(self.clock_m[:, 0], nan=0.0) / C_MPS)
