"""The ``ins`` method of the pipeline: the GNSS/INS window with the bag's IMU and the dataset's extrinsics.

- IMU: the raw samples of the bag's IMU topic (:func:`skyfactor.experiments.datasets.imu.read_imu`); without
  usable samples (no bag, no topic, a wrong message type, ...) ``ins`` is not applicable, with the reason,
  and every other method runs as before;
- lever arm: ``[extrinsics] gnss_antenna_m - imu_m`` (either missing: taken as the body origin);
- gravity and noise densities: ``[imu] gravity_mps2``, ``gyro_noise_dps_rthz``, ``accel_noise_mps2_rthz``
  when given (else the defaults of :class:`skyfactor.estimation.ins.InsSettings`);
- the measurement model, heading and camera / LiDAR inputs as ``window`` gets them
  (:func:`.estimation.window_inputs`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from ...estimation.solution import Estimator, Solution

if TYPE_CHECKING:
    from ...estimation.ins import InsSettings
    from ...estimation.wls import WlsSettings
    from ...gnss.epoch import MeasurementTable
    from ...gnss.navdata import NavData
    from ..datasets import DatasetConfig
    from ..datasets.imu import ImuRead
    from .settings import PipelineSettings
    from .types import Perception

__all__ = ["InsInput", "ins_input", "ins_settings", "solve_ins_method"]


@dataclass(frozen=True)
class InsInput:
    """What ``ins`` takes from the dataset beyond the GNSS: the IMU samples and the extrinsics."""

    imu: ImuRead
    """The bag's IMU samples (or why there are none) and the notes about them."""
    lever_arm_m: tuple[float, float, float]
    """The antenna in the IMU frame [m]."""
    lever_source: str
    """Where the lever arm came from."""
    config: DatasetConfig
    """The dataset (gravity and noise of ``[imu]``)."""


def ins_input(config: DatasetConfig) -> InsInput:
    """Read the IMU of the dataset's bag and its extrinsics (never raises for a bad bag)."""
    from ..datasets.imu import read_imu

    ant = config.antenna_body_m
    imu_m = config.imu_body_m
    lever = tuple(a - b for a, b in zip(ant or (0.0, 0.0, 0.0), imu_m or (0.0, 0.0, 0.0), strict=True))
    if ant is not None and imu_m is not None:
        src = "[extrinsics] gnss_antenna_m - imu_m"
    else:
        missing = " and ".join(n for n, v in (("gnss_antenna_m", ant), ("imu_m", imu_m)) if v is None)
        src = f"[extrinsics] {missing} not given: taken as the body origin"
    return InsInput(read_imu(config), (lever[0], lever[1], lever[2]), src, config)


def ins_settings(settings: PipelineSettings, ws: WlsSettings, inp: InsInput) -> InsSettings:
    """:class:`~skyfactor.estimation.ins.InsSettings` with the window's measurement model (systems and masks of
    ``ws``, C/N0 + elevation weighting), the lever arm, and the gravity and noise of ``[imu]``."""
    from ...estimation.ins import InsSettings

    base = InsSettings()
    imu_cfg = inp.config.imu
    noise = base.imu
    if imu_cfg.gyro_noise_dps_rthz is not None:
        noise = replace(noise, gyro_noise_radps_rthz=math.radians(imu_cfg.gyro_noise_dps_rthz))
    if imu_cfg.accel_noise_mps2_rthz is not None:
        noise = replace(noise, accel_noise_mps2_rthz=imu_cfg.accel_noise_mps2_rthz)
    return replace(
        base,
        wls=replace(ws, weighting=base.wls.weighting),
        imu=noise,
        lever_arm_m=inp.lever_arm_m,
        gravity_mps2=imu_cfg.gravity_mps2,
    )


def solve_ins_method(
    table: MeasurementTable,
    nav: NavData,
    ws: WlsSettings,
    perception: Perception,
    settings: PipelineSettings,
    inp: InsInput | None,
) -> tuple[Solution, str, str]:
    """``ins``'s solution, '' and its note; or a not-applicable solution, the reason and ''."""
    from ...estimation.ins import run_ins
    from .estimation import not_applicable_solution, window_inputs

    if inp is None or inp.imu.data is None:
        why = f"needs an IMU: {'no IMU input' if inp is None else inp.imu.problem}"
        return not_applicable_solution(table, Estimator.INS, ws.systems, why), why, ""
    iset = ins_settings(settings, ws, inp)
    heading, pin = window_inputs(table, perception)
    res = run_ins(
        table, nav.iono_gps, inp.imu.data, iset, iono_bds=nav.iono_bds, heading=heading, perception=pin
    )
    parts = [
        f"IMU {inp.imu.data.n} samples; lever arm {list(inp.lever_arm_m)} m ({inp.lever_source})",
        f"{int(res.imu_only.sum())} epochs carried by the IMU alone",
        "AHRS heading factor" if heading is not None else "no AHRS heading",
        "camera NLOS corrections" if pin is not None else "no camera",
    ]
    notes = list(inp.imu.notes) + list(res.notes)
    if notes:
        parts.append(f"{len(notes)} IMU notes, first: {notes[0]}")
    return res.solution, "", "; ".join(parts)
