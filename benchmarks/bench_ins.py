"""Benchmark: the GNSS/INS window (``ins``) against the GNSS-only window with AHRS heading (``window``).

Simulated canyons (fresh seeds, never the ones the defaults were chosen on): the simulator's GNSS written as
RINEX and read back through the loaders, its 100 Hz IMU (the MTi-10-class MEMS error model of
:mod:`skyfactor.experiments.simulation.imu`) and AHRS taken from the simulator directly (no images are
rendered). Both methods get the same AHRS heading with its bias removed against the Doppler
course (:func:`skyfactor.experiments.pipeline.heading.aligned_heading`, as ``skyfactor run`` does without a
camera). No camera / LiDAR: GNSS-only pseudoranges for both.

Modes:

- ``accuracy``: mean 2D error of ``ins`` and ``window`` per scene and seed, availability, their ratio
  (target: ``ins`` <= 0.6 x ``window``, 100 % availability);
- ``outage``: a GNSS outage of ``--outage-s`` seconds cut into the recording while the car moves (records
  removed, epochs kept), on ``--scenes`` (open sky and the canyons): horizontal error at the end of the
  outage and the reported 95 % horizontal bound (target: <= 10 m and inside the bound);
- ``speed``: GNSS epochs per second of ``run_ins`` end to end on 300 epochs with 100 Hz IMU (median of
  ``--runs`` runs, wall clock and CPU time; the machine is shared, so the figures are under load).

Usage: ``python benchmarks/bench_ins.py accuracy|outage|speed [--seeds 101,102] [--epochs 300]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

SCENES = ("canyon-regular", "canyon-irregular")
CHI2_2D_95 = 5.991
"""95 % quantile of chi-square with 2 degrees of freedom (the horizontal error ellipse)."""


@dataclass
class Case:
    table: Any
    nav: Any
    truth_ecef_m: np.ndarray
    imu: Any
    heading: Any
    lever_arm_m: tuple[float, float, float]
    speed_mps: np.ndarray


def make_case(scene_name: str, seed: int, epochs: int, tmp: Path, mems: bool = True) -> Case:
    from skyfactor.estimation.ins import ImuData
    from skyfactor.estimation.window import HeadingInput
    from skyfactor.estimation.wls import WlsSettings, solve_wls
    from skyfactor.experiments.pipeline.heading import aligned_heading
    from skyfactor.experiments.simulation.recording import write_gnss_files
    from skyfactor.experiments.simulation.scene import load_scene
    from skyfactor.experiments.simulation.simulator import Simulator
    from skyfactor.experiments.spp import load_rinex

    scene = load_scene(scene_name)
    scene = replace(scene, imu=replace(scene.imu, mems=mems))
    sim = Simulator(scene, epochs, seed)
    rec = sim.run_gnss()
    out = tmp / f"{scene_name}-{seed}"
    files = write_gnss_files(sim, rec, out)
    systems = tuple(scene.gnss.systems)
    _, nav, table = load_rinex(files["obs"], [files["nav"]], systems)
    st = sim.trajectory.at(rec.t_rel_s)
    truth = sim.model.enu_to_ecef(st.p_enu_m)
    imu_s = sim.imu()
    t_abs0 = rec.week * 604800.0 + float(rec.tow_s[0])
    imu = ImuData(t_abs0 + imu_s.t_s, imu_s.gyro_radps, imu_s.accel_mps2)
    ahrs = np.interp(rec.t_rel_s, imu_s.t_s, np.unwrap(imu_s.heading_ahrs_rad)) % (2 * math.pi)
    ws = WlsSettings(systems=systems)
    ref = solve_wls(table, nav.iono_gps, ws, iono_bds=nav.iono_bds)
    from skyfactor.estimation.inputs import filled_positions

    al = aligned_heading(table, filled_positions(ref), ahrs, ws)
    sigma = np.where(np.isfinite(al.sigma_rad), al.sigma_rad, math.radians(3.0))
    heading = HeadingInput(al.heading_rad, sigma)
    ant = (0.0, 0.0, float(scene.motion.antenna_height_m))
    imu_m = (0.0, 0.0, 1.0)
    lever = (ant[0] - imu_m[0], ant[1] - imu_m[1], ant[2] - imu_m[2])
    speed = np.hypot(st.v_enu_mps[:, 0], st.v_enu_mps[:, 1])
    return Case(table, nav, truth, imu, heading, lever, speed)


def errors_2d(sol: Any, truth_ecef_m: np.ndarray) -> np.ndarray:
    from skyfactor.gnss.frames import ecef_to_llh, rot_enu_ecef

    llh = ecef_to_llh(truth_ecef_m[0])
    rot = rot_enu_ecef(float(llh[0]), float(llh[1]))
    d = (sol.p_ecef_m - truth_ecef_m) @ rot.T
    return np.asarray(np.hypot(d[:, 0], d[:, 1]))


def bound_95_2d(sol: Any, truth_ecef_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per epoch: the horizontal error's Mahalanobis distance^2 and the 95 % bound's semi-major axis [m]."""
    from skyfactor.gnss.frames import ecef_to_llh, rot_enu_ecef

    llh = ecef_to_llh(truth_ecef_m[0])
    rot = rot_enu_ecef(float(llh[0]), float(llh[1]))
    d = (sol.p_ecef_m - truth_ecef_m) @ rot.T
    m2 = np.full(d.shape[0], np.nan)
    semi = np.full(d.shape[0], np.nan)
    for i in np.flatnonzero(sol.ok):
        c = (rot @ sol.cov_ecef_m2[i] @ rot.T)[:2, :2]
        m2[i] = float(d[i, :2] @ np.linalg.solve(c, d[i, :2]))
        semi[i] = math.sqrt(CHI2_2D_95 * float(np.linalg.eigvalsh(c)[-1]))
    return m2, semi


def run_methods(case: Case, table: Any | None = None) -> tuple[Any, Any]:
    from skyfactor.estimation.ins import InsSettings, run_ins
    from skyfactor.estimation.window import WindowSettings, run_window

    tab = case.table if table is None else table
    systems = tuple(sorted(set(tab.system.tolist())))
    wb = WindowSettings()
    wset = replace(wb, wls=replace(wb.wls, systems=systems))
    ib = InsSettings()
    iset = replace(ib, wls=replace(ib.wls, systems=systems), lever_arm_m=case.lever_arm_m)
    win = run_window(tab, case.nav.iono_gps, wset, iono_bds=case.nav.iono_bds, heading=case.heading).solution
    ins = run_ins(tab, case.nav.iono_gps, case.imu, iset, iono_bds=case.nav.iono_bds, heading=case.heading)
    return win, ins


def accuracy(args: argparse.Namespace) -> int:
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        for scene in SCENES:
            for seed in args.seeds:
                case = make_case(scene, seed, args.epochs, Path(tmp))
                win, ins = run_methods(case)
                e_w, e_i = errors_2d(win, case.truth_ecef_m), errors_2d(ins.solution, case.truth_ecef_m)
                mw, mi = float(np.nanmean(e_w[win.ok])), float(np.nanmean(e_i[ins.solution.ok]))
                ratios.append(mi / mw)
                print(
                    f"{scene} seed {seed}: window mean 2D {mw:.2f} m (avail {win.ok.mean():.3f}), "
                    f"ins {mi:.2f} m (avail {ins.solution.ok.mean():.3f}), ratio {mi / mw:.2f}"
                )
    print(
        f"ratio ins / window: median {statistics.median(ratios):.2f}, max {max(ratios):.2f} (target <= 0.6)"
    )
    return 0


def outage(args: argparse.Namespace) -> int:
    from skyfactor.gnss.epoch import MeasurementTable

    with tempfile.TemporaryDirectory() as tmp:
        for scene in args.scenes:
            for seed in args.seeds:
                case = make_case(scene, seed, args.epochs, Path(tmp))
                tab = case.table
                # the outage starts at the first epoch after 60 s where the car has been moving for 5 s
                moving = case.speed_mps > 3.0
                start = next(i for i in range(60, tab.n_epochs) if moving[i - 5 : i + 1].all())
                stop = start + int(args.outage_s)
                keep = (tab.epoch_index < start) | (tab.epoch_index >= stop)
                fields = {}
                m = tab.sat.shape[0]
                for name in MeasurementTable.__dataclass_fields__:
                    v = getattr(tab, name)
                    per_ep = name in ("week", "tow_s", "flag", "line", "epoch_start")
                    fields[name] = (
                        v[keep] if isinstance(v, np.ndarray) and not per_ep and v.shape[:1] == (m,) else v
                    )
                counts = np.bincount(tab.epoch_index[keep], minlength=tab.n_epochs)
                fields["epoch_start"] = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
                cut = MeasurementTable(**fields)
                _, ins = run_methods(case, cut)
                sol = ins.solution
                e = errors_2d(sol, case.truth_ecef_m)
                m2, semi = bound_95_2d(sol, case.truth_ecef_m)
                end = stop - 1
                speed = float(np.mean(case.speed_mps[start:stop]))
                print(
                    f"{scene} seed {seed}: outage epochs {start}..{end} ({args.outage_s:g} s at {speed:.1f} m/s): "
                    f"end error {e[end]:.2f} m, 95 % bound {semi[end]:.2f} m, inside: "
                    f"{bool(m2[end] <= CHI2_2D_95)}; error before {e[start - 1]:.2f} m; available "
                    f"{bool(sol.ok[start:stop].all())}"
                )
    return 0


def speed(args: argparse.Namespace) -> int:
    from skyfactor.estimation.ins import InsSettings, run_ins

    with tempfile.TemporaryDirectory() as tmp:
        case = make_case(SCENES[0], args.seeds[0], 300, Path(tmp))
    systems = tuple(sorted(set(case.table.system.tolist())))
    ib = InsSettings()
    iset = replace(ib, wls=replace(ib.wls, systems=systems), lever_arm_m=case.lever_arm_m)
    wall, cpu = [], []
    for _ in range(args.runs):
        t0, c0 = time.perf_counter(), time.process_time()
        run_ins(
            case.table, case.nav.iono_gps, case.imu, iset, iono_bds=case.nav.iono_bds, heading=case.heading
        )
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    n = case.table.n_epochs
    print(
        f"ins, {n} epochs, {case.imu.n} IMU samples: wall median {statistics.median(wall):.2f} s "
        f"({n / statistics.median(wall):.0f} epochs/s), CPU median {statistics.median(cpu):.2f} s "
        f"({n / statistics.median(cpu):.0f} epochs/s) over {args.runs} runs (shared machine, under load)"
    )
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=("accuracy", "outage", "speed"))
    ap.add_argument("--seeds", type=lambda s: [int(x) for x in s.split(",")], default=[101, 102])
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--outage-s", type=float, default=20.0)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument(
        "--scenes",
        type=lambda s: s.split(","),
        default=["open-sky", *SCENES],
        help="scenes of the outage mode (default: open-sky and both canyons)",
    )
    args = ap.parse_args()
    return {"accuracy": accuracy, "outage": outage, "speed": speed}[args.mode](args)


if __name__ == "__main__":
    raise SystemExit(main())
