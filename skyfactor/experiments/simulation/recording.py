"""Writing a simulated drive as a recording folder: RINEX, ROS bag, truth files and ``dataset.toml``."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ...gnss.frames import ecef_to_llh
from ...gnss.rinex_nav_write import write_nav
from ...gnss.rinex_obs import ObsHeader, write_obs
from .dataset import write_dataset_toml
from .gnss_sim import BUDGET_TERMS, GnssRecording, signal_stats
from .signals import CODES, SignalClass

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["RecordingFiles", "write_gnss_files", "write_recording", "write_truth"]

FloatArray = npt.NDArray[np.float64]

CLASS_NAMES = {
    int(SignalClass.LOS): "los",
    int(SignalClass.NLOS): "nlos",
    int(SignalClass.BLOCKED): "blocked",
}


@dataclass(frozen=True)
class RecordingFiles:
    """What :func:`write_recording` wrote."""

    out_dir: Path
    files: dict[str, Path]
    epochs: int
    stats: dict[str, float]
    timing_s: dict[str, float] = field(default_factory=dict)
    size_bytes: int = 0


def write_gnss_files(sim: Simulator, rec: GnssRecording, out_dir: Path) -> dict[str, Path]:
    """``obs.rnx`` (RINEX 3.04, received signals only) and ``nav.rnx`` (the ephemerides used)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    date = sim.run_date_utc()
    nav_path = out_dir / "nav.rnx"
    write_nav(nav_path, sim.nav, run_date_utc=date)
    keep = rec.received
    sat = rec.sat[keep]
    systems = sorted({str(s)[0] for s in sim.model.sats})
    obs: dict[str, FloatArray] = {}
    sysk = sat.astype("<U1")
    for s in systems:
        c, d, n = CODES[s]
        for code in (c, d, n):
            obs.setdefault(code, np.full(sat.shape[0], np.nan))
        m = sysk == s
        obs[c][m] = rec.pr_m[keep][m]
        obs[d][m] = rec.doppler_hz[keep][m]
        obs[n][m] = rec.cn0_dbhz[keep][m]
    p0 = sim.model.enu_to_ecef(sim.trajectory.p_enu_m[0])
    header = ObsHeader(
        obs_types={s: CODES[s] for s in systems},
        approx_position_ecef_m=np.round(p0, 1),
        antenna_delta_hen_m=np.zeros(3),
        marker_name=sim.scene.name,
        receiver="SKYFACTOR SIM",
        antenna="SIM ANTENNA",
        interval_s=1.0 / sim.scene.receiver.rate_hz,
        leap_seconds=sim.leap_s,
        comments=(
            f"skyfactor simulation of scene {sim.scene.name}, seed {sim.seed}",
            "pseudoranges: true iono/tropo/orbits differ from the broadcast models (truth/signals.csv)",
        ),
    )
    obs_path = out_dir / "obs.rnx"
    write_obs(
        obs_path,
        header,
        np.full(rec.tow_s.shape[0], rec.week),
        rec.tow_s,
        rec.epoch_index[keep],
        sat,
        obs,
        program="skyfactor",
        run_by="simulate",
        run_date_utc=date,
    )
    return {"obs": obs_path, "nav": nav_path}


def _fmt(x: float) -> str:
    return "" if not math.isfinite(x) else repr(float(x))


def write_truth(sim: Simulator, rec: GnssRecording, out_dir: Path) -> dict[str, Path]:
    """``truth/trajectory.csv`` (one row per GNSS epoch, the position at the epoch's true reception time) and
    ``truth/signals.csv`` (one row per satellite above the horizon and epoch; after the contract's columns the
    error terms :data:`~.gnss_sim.BUDGET_TERMS` [m]: ionosphere and troposphere minus the receiver's models,
    broadcast orbit and clock error, multipath / NLOS tracking error, diffraction extra path, white noise)."""
    tdir = out_dir / "truth"
    tdir.mkdir(parents=True, exist_ok=True)
    st = sim.trajectory.at(rec.t_rel_s - rec.clock_bias_s)  # at the true reception times
    p_ecef = sim.model.enu_to_ecef(st.p_enu_m)
    llh = ecef_to_llh(p_ecef)
    lines = ["week,tow,lat_deg,lon_deg,h_m,ve_mps,vn_mps,vu_mps,heading_deg"]
    for k in range(rec.tow_s.shape[0]):
        lines.append(
            ",".join(
                [
                    str(rec.week),
                    _fmt(rec.tow_s[k]),
                    _fmt(math.degrees(llh[k, 0])),
                    _fmt(math.degrees(llh[k, 1])),
                    _fmt(llh[k, 2]),
                    _fmt(st.v_enu_mps[k, 0]),
                    _fmt(st.v_enu_mps[k, 1]),
                    _fmt(st.v_enu_mps[k, 2]),
                    _fmt(math.degrees(st.heading_rad[k])),
                ]
            )
        )
    traj_path = tdir / "trajectory.csv"
    traj_path.write_text("\n".join(lines) + "\n")
    rows = [",".join(["week,tow,sat,class,extra_delay_m,cn0_dbhz,el_deg,az_deg,reflector", *BUDGET_TERMS])]
    terms = [np.asarray(getattr(rec, name)) for name in BUDGET_TERMS]
    for j in range(rec.sat.shape[0]):
        k = int(rec.epoch_index[j])
        rows.append(
            f"{rec.week},{_fmt(rec.tow_s[k])},{rec.sat[j]},{CLASS_NAMES[int(rec.cls[j])]},"
            f"{_fmt(rec.nlos_excess_m[j])},{_fmt(rec.cn0_dbhz[j])},{_fmt(math.degrees(rec.el_rad[j]))},"
            f"{_fmt(math.degrees(rec.az_rad[j]))},{rec.facade_id[j]}," + ",".join(_fmt(t[j]) for t in terms)
        )
    sig_path = tdir / "signals.csv"
    sig_path.write_text("\n".join(rows) + "\n")
    return {"trajectory": traj_path, "signals": sig_path}


def write_recording(
    sim: Simulator, rec: GnssRecording, out_dir: Path, sensors: bool = True
) -> RecordingFiles:
    """Write everything of a simulated drive into ``out_dir``."""
    timing: dict[str, float] = {}
    t0 = time.perf_counter()
    files = write_gnss_files(sim, rec, out_dir)
    files.update(write_truth(sim, rec, out_dir))
    timing["write_gnss"] = time.perf_counter() - t0
    if sensors:
        from .bag import write_sensor_bag

        t1 = time.perf_counter()
        files["bag"], sensor_timing = write_sensor_bag(sim, rec, out_dir / "sensors.bag")
        timing.update(sensor_timing)
        timing["sensors"] = time.perf_counter() - t1
    files["dataset"] = write_dataset_toml(sim, out_dir, files)
    size = sum(p.stat().st_size for p in files.values() if p.exists())
    return RecordingFiles(out_dir, files, int(rec.tow_s.shape[0]), signal_stats(rec), timing, size)
