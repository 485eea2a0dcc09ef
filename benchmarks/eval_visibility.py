"""Accuracy benchmark: satellite visibility (LOS / NLOS / FOLIAGE) and confidence calibration on simulated drives.

Run: ``.venv/bin/python benchmarks/eval_visibility.py DIR [DIR ...] [--methods default,paper]
[--max-epochs N] [--csv CALLS.csv]`` where each DIR is a ``skyfactor simulate`` recording (its
``truth/signals.csv`` is the reference). Without DIR it simulates ``--scenes`` (default: both built-in canyons
and ``canyon-narrow``) on ``--seeds`` (default 7101,7102: not the demo's 2020 / 2021) into a temporary folder.

For every epoch with an image, every received satellite (truth LOS or NLOS) above the elevation mask is
classified with the true vehicle heading (``truth/trajectory.csv``, heading sigma 0.3 deg) and with the AHRS
heading aligned to the camera and C/N0 (the pipeline's default, sigma 2 deg). Satellite directions are the
simulator's (the true position). The truth of a FOLIAGE call: the signal is LOS and its direct ray crosses a
tree canopy; the simulator's world is rebuilt from the scene and seed named in ``obs.rnx`` and the ray cast
again against the trees (``World.cast(..., "soft")``, the test the simulator's propagation makes).

Reports, per recording, method and heading: LOS accuracy (LOS or FOLIAGE called for a truth LOS), NLOS
accuracy, the FOLIAGE class (calls, right = LOS through a canopy, recall of the canopy signals), and the
calibration of the confidence (accuracy per confidence bin and among calls with confidence >= 0.9, where a
call is right when its LOS / NLOS sense is).

``--pipeline`` also runs ``fg-nc`` and ``window`` on each recording with FOLIAGE on and off
(``PipelineSettings.foliage``) and prints their mean 2-D errors.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

CALL_COLUMNS = (
    "recording",
    "method",
    "heading",
    "tow",
    "sat",
    "truth",
    "pred",
    "confidence",
    "boundary_px",
    "sigma_px",
    "el_deg",
)
"""Columns of ``--csv``: one row per satellite call (truth ``los``, ``los-canopy`` or ``nlos``)."""


def scene_and_seed(rec_dir: Path) -> tuple[str, int] | None:
    """The scene and seed a recording was simulated with (from the comment ``obs.rnx`` carries)."""
    with (rec_dir / "obs.rnx").open(encoding="ascii", errors="replace") as fh:
        for line in itertools.islice(fh, 60):
            m = re.search(r"simulation of scene (\S+), seed (\d+)", line)
            if m:
                return m.group(1).rstrip(","), int(m.group(2))
    return None


def canopy_truth(
    rec_dir: Path, epochs: int, tow: np.ndarray, el_deg: np.ndarray, az_deg: np.ndarray
) -> np.ndarray:
    """(N,) the direct ray of each (tow, el, az) crosses a tree canopy, from the rebuilt simulator world."""
    from skyfactor.experiments.simulation import Simulator, load_scene

    found = scene_and_seed(rec_dir)
    if found is None:
        return np.zeros(tow.shape, dtype=bool)
    scene, seed = found
    sim = Simulator(load_scene(scene), epochs=epochs, seed=seed)
    out = np.zeros(tow.shape, dtype=bool)
    el, az = np.radians(el_deg), np.radians(az_deg)
    u = np.stack([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)], axis=1)
    for t in np.unique(tow):
        sel = tow == t
        st = sim.trajectory.at(np.array([float(t) - sim.tow0_s]))
        hits = sim.world.cast(st.p_enu_m[0], u[sel], None, "soft")
        out[sel] = np.isfinite(hits.t_m)
    return out


def evaluate_recording(
    rec_dir: Path, methods: list[str], max_epochs: int, elev_mask_deg: float
) -> list[dict[str, Any]]:
    """One row per satellite call of the recording (see :data:`CALL_COLUMNS`)."""
    from skyfactor.estimation.inputs import filled_positions
    from skyfactor.estimation.wls import WlsSettings, solve_wls
    from skyfactor.experiments.datasets import SensorBag, load_dataset, read_truth
    from skyfactor.experiments.pipeline import PipelineSettings, camera_aligned_heading, record_el_az
    from skyfactor.experiments.spp import load_rinex
    from skyfactor.perception.classes import Visibility
    from skyfactor.perception.sky import sky_settings_for
    from skyfactor.perception.visibility import VisibilitySettings, classify_satellites

    config = load_dataset(rec_dir / "dataset.toml")
    truth = read_truth(config.truth)
    assert truth.heading_deg is not None
    sig = np.genfromtxt(
        rec_dir / "truth" / "signals.csv", delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    tow_ep = np.unique(sig["tow"])[:max_epochs]
    week = np.full(tow_ep.shape, int(sig["week"][0]))
    cam = config.camera
    assert cam is not None
    _, nav, table = load_rinex(config.obs, config.nav, config.systems)
    ws = WlsSettings(systems=tuple(config.systems))
    ref = solve_wls(table, nav.iono_gps, ws, iono_bds=nav.iono_bds)
    p_ref = filled_positions(ref)
    el_r, az_r = record_el_az(table, p_ref)
    in_view = table.sv_ok & np.isfinite(el_r) & (np.nan_to_num(el_r, nan=-1.0) >= ws.elev_mask_rad)
    with SensorBag(config, table.week, table.tow_s) as gbag:
        aligned = camera_aligned_heading(
            gbag, table, p_ref, config, ws, PipelineSettings(), el_r, az_r, in_view
        )
    aligned_by_tow = dict(zip(np.round(table.tow_s, 3), aligned.heading_rad, strict=True))
    rec_sel = (
        np.isin(sig["tow"], tow_ep)
        & np.isin(sig["class"], ["los", "nlos"])
        & (sig["el_deg"] >= elev_mask_deg)
    )
    canopy = np.zeros(sig.shape[0], dtype=bool)
    los_rows = rec_sel & (sig["class"] == "los")
    canopy[los_rows] = canopy_truth(
        rec_dir,
        len(np.unique(sig["tow"])),
        sig["tow"][los_rows].astype(float),
        sig["el_deg"][los_rows].astype(float),
        sig["az_deg"][los_rows].astype(float),
    )
    sky = sky_settings_for(cam.sky_model)
    rows: list[dict[str, Any]] = []
    with SensorBag(config, week, tow_ep) as bag:
        for i, tow in enumerate(tow_ep):
            fr = bag.frame(i, scan=False)
            sel = rec_sel & (sig["tow"] == tow)
            if fr.image is None or not np.any(sel):
                continue
            el = np.radians(sig["el_deg"][sel].astype(float))
            az = np.radians(sig["az_deg"][sel].astype(float))
            tcls = np.where(sig["class"][sel] == "nlos", "nlos", np.where(canopy[sel], "los-canopy", "los"))
            k = int(np.argmin(np.abs(truth.tow_s - tow)))
            headings = {
                "true": (math.radians(float(truth.heading_deg[k])), 0.3),
                "aligned": (float(aligned_by_tow.get(round(float(tow), 3), math.nan)), 2.0),
            }
            for meth in methods:
                for hname, (hd, sig_deg) in headings.items():
                    if not math.isfinite(hd):
                        continue
                    call = classify_satellites(
                        fr.image, cam.model, el, az, hd, mount=cam.mount, method=meth,
                        settings=VisibilitySettings(sigma_heading_rad=math.radians(sig_deg)), sky_settings=sky,
                    )  # fmt: skip
                    for j in np.flatnonzero(call.cls != Visibility.UNKNOWN):
                        rows.append(
                            {
                                "recording": rec_dir.name,
                                "method": meth,
                                "heading": hname,
                                "tow": float(tow),
                                "sat": str(sig["sat"][sel][j]),
                                "truth": str(tcls[j]),
                                "pred": Visibility(int(call.cls[j])).label,
                                "confidence": float(call.confidence[j]),
                                "boundary_px": float(call.boundary_distance_px[j]),
                                "sigma_px": float(call.sigma_px[j]),
                                "el_deg": float(np.degrees(el[j])),
                            }
                        )
    return rows


def summarise(rows: list[dict[str, Any]]) -> list[str]:
    """One line (and a calibration line) per recording, method and heading."""
    out = []
    keys = sorted({(r["recording"], r["method"], r["heading"]) for r in rows})
    for key in keys:
        part = [r for r in rows if (r["recording"], r["method"], r["heading"]) == key]
        t = np.array([r["truth"] for r in part])
        p = np.array([r["pred"] for r in part])
        c = np.array([r["confidence"] for r in part])
        t_los = t != "nlos"
        p_los = p != "nlos"
        right = t_los == p_los
        hi = c >= 0.9
        fol = p == "foliage"
        hi_acc = 100 * right[hi].mean() if hi.any() else math.nan
        line = (
            f"{key[0]:<26} {key[1]:<8} heading={key[2]:<7} n={len(t):5d} "
            f"LOS {100 * np.mean(p_los[t_los]):6.2f} %  NLOS {100 * np.mean(~p_los[~t_los]):6.2f} %  "
            f"conf>=0.9: {100 * hi.mean():5.1f} % of calls, {hi_acc:6.2f} % right"
        )
        n_can = int(np.sum(t == "los-canopy"))
        line += (
            f"; foliage calls {int(fol.sum())} ({int(np.sum(fol & (t == 'los-canopy')))} through a canopy, "
            f"{int(np.sum(fol & (t == 'nlos')))} NLOS), canopy signals {n_can} "
            f"({int(np.sum((t == 'los-canopy') & fol))} called foliage, "
            f"{int(np.sum((t == 'los-canopy') & (p == 'nlos')))} NLOS)"
        )
        out.append(line)
        bins = [0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99, 1.01]
        cal = []
        for lo, up in itertools.pairwise(bins):
            b = (c >= lo) & (c < up)
            if b.any():
                cal.append(f"[{lo:.2f},{up:.2f}) n={int(b.sum())} acc={right[b].mean():.3f}")
        out.append("    " + "; ".join(cal))
    return out


def pipeline_effect(rec_dir: Path) -> list[str]:
    """Mean 2-D error of fg-nc and window with FOLIAGE on and off (the same recording)."""
    from skyfactor.estimation.solution import Estimator
    from skyfactor.experiments.datasets import load_dataset
    from skyfactor.experiments.pipeline import PipelineSettings, run_dataset

    config = load_dataset(rec_dir / "dataset.toml")
    lines = []
    res = {}
    for fol in (False, True):
        st = PipelineSettings(
            methods=(Estimator.WLS, Estimator.WLS_NE, Estimator.WLS_NC, Estimator.FG_NC, Estimator.WINDOW),
            foliage=fol,
            sky_image_samples=0,
            progress=False,
        )
        r = run_dataset(config, st)
        res[fol] = r.metrics["methods"]
        n_fol = int(np.sum(r.perception.cls == 3))
        lines.append(f"{rec_dir.name:<26} foliage={'on ' if fol else 'off'} foliage records {n_fol}")
    for m in ("wls-ne", "wls-nc", "fg-nc", "window"):
        a, b = res[False].get(m, {}), res[True].get(m, {})
        lines.append(
            f"    {m:<7} mean 2-D {a.get('mean_2d_m', math.nan):7.3f} -> {b.get('mean_2d_m', math.nan):7.3f} m, "
            f"rms {a.get('rms_2d_m', math.nan):7.3f} -> {b.get('rms_2d_m', math.nan):7.3f} m"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("dirs", nargs="*", type=Path)
    parser.add_argument("--methods", default="default,paper")
    parser.add_argument("--max-epochs", type=int, default=10_000)
    parser.add_argument("--elev-mask-deg", type=float, default=15.0)
    parser.add_argument("--scenes", default="canyon-regular,canyon-irregular,canyon-narrow")
    parser.add_argument("--seeds", default="7101,7102")
    parser.add_argument("--epochs", type=int, default=100)
    parser.add_argument("--csv", type=Path, help="write every call (CALL_COLUMNS) to this file")
    parser.add_argument("--pipeline", action="store_true", help="fg-nc / window with FOLIAGE on and off")
    args = parser.parse_args()
    dirs = list(args.dirs)
    if not dirs:
        tmp = Path(tempfile.mkdtemp(prefix="skyfactor-vis-"))
        for scene in args.scenes.split(","):
            for seed in args.seeds.split(","):
                d = tmp / f"{scene}-{seed}"
                t0 = time.perf_counter()
                subprocess.run(
                    [sys.executable, "-m", "skyfactor", "simulate", scene, "--out", str(d),
                     "--epochs", str(args.epochs), "--seed", seed],
                    check=True, stdout=subprocess.DEVNULL,
                )  # fmt: skip
                print(f"simulated {d} in {time.perf_counter() - t0:.1f} s", flush=True)
                dirs.append(d)
    rows: list[dict[str, Any]] = []
    for d in dirs:
        part = evaluate_recording(d, args.methods.split(","), args.max_epochs, args.elev_mask_deg)
        rows += part
        for line in summarise(part):
            print(line, flush=True)
        if args.pipeline:
            for line in pipeline_effect(d):
                print(line, flush=True)
    if args.csv is not None:
        with args.csv.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(CALL_COLUMNS))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
