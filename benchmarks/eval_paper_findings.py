"""The paper's findings (Bai, Wen, Hsu 2020) measured on the simulated world, on fresh seeds.

    .venv/bin/python benchmarks/eval_paper_findings.py [--epochs 300] [--regular 7301,7302]
        [--irregular 7401,7402] [--open-sky 7501,7502,7503] [--out DIR] [--json FILE]

Seeds are not the demo's (2020/2021) nor any used to tune the simulator. For each canyon recording (whole
recording, sensors included, then ``run_dataset`` with wls, wls-ne, wls-nc, fg-nc, window and a second
wls-nc run with the other uncorrected-NLOS policy) it prints the mean 2D errors and the acceptance ratios:

- WLS-NE mean 2D over WLS's on the epochs WLS-NE solves (>= 1.5 regular, >= 1.3 irregular) and its
  availability (5-20 % regular, 25-50 % irregular);
- wls-nc / wls (<= 0.85) for both policies of :class:`skyfactor.estimation.nlos.UncorrectedNlos`;
- fg-nc / wls (<= 0.6), window / wls (<= 0.35), worst-epoch wls 2D (> 60 m on canyon-regular);

and, where a WLS-NE finding fails, per-satellite evidence: each LOS satellite's share of the WLS-NE epochs
and the RMS of its true error terms (truth/signals.csv). Open-sky seeds give the WLS horizontal RMS (GNSS
only; target 1.5-4 m, the Nagoya recording 3.0 m).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np


def _open_sky(seeds: list[int], epochs: int) -> list[dict[str, Any]]:
    from skyfactor.estimation.wls import WlsSettings
    from skyfactor.experiments.simulation import Simulator, load_scene
    from skyfactor.experiments.simulation.recording import write_gnss_files
    from skyfactor.experiments.spp import run_spp
    from skyfactor.gnss.frames import ecef_to_enu

    out = []
    for seed in seeds:
        sim = Simulator(load_scene("open-sky"), epochs, seed)
        rec = sim.run_gnss()
        with tempfile.TemporaryDirectory() as tmp:
            files = write_gnss_files(sim, rec, Path(tmp))
            sol = run_spp(files["obs"], [files["nav"]], WlsSettings(systems=("G", "C"))).solution
        truth = sim.model.enu_to_ecef(sim.trajectory.at(rec.t_rel_s - rec.clock_bias_s).p_enu_m)
        enu = np.array([ecef_to_enu(p, t) for p, t in zip(sol.p_ecef_m, truth, strict=True)])
        e2 = np.hypot(enu[:, 0], enu[:, 1])
        row = {"scene": "open-sky", "seed": seed, "wls_rms_2d_m": float(np.sqrt(np.nanmean(e2**2)))}
        print(f"open-sky seed {seed}: WLS horizontal RMS {row['wls_rms_2d_m']:.2f} m", flush=True)
        out.append(row)
    return out


def _signal_terms(path: Path) -> dict[tuple[float, str], dict[str, Any]]:
    with path.open() as f:
        return {(round(float(r["tow"]), 3), r["sat"]): r for r in csv.DictReader(f)}


def _canyon(name: str, seed: int, epochs: int, out: Path) -> dict[str, Any]:
    from skyfactor.estimation.nlos import UncorrectedNlos
    from skyfactor.experiments.datasets import load_dataset
    from skyfactor.experiments.pipeline import PipelineSettings, parse_methods, run_dataset
    from skyfactor.experiments.simulation import load_scene, simulate

    rec_dir = out / f"{name}_{seed}"
    t0 = time.perf_counter()
    simulate(load_scene(name), rec_dir, epochs=epochs, seed=seed)
    t_sim = time.perf_counter() - t0
    cfg = load_dataset(rec_dir / "dataset.toml")
    base = PipelineSettings(methods=parse_methods("wls,wls-ne,wls-nc,fg-nc,window"), progress=False)
    res = run_dataset(cfg, base)
    policy = base.nc_uncorrected
    other = UncorrectedNlos.EXCLUDE if policy is UncorrectedNlos.KEEP else UncorrectedNlos.KEEP
    res2 = run_dataset(cfg, replace(base, methods=parse_methods("wls-nc"), nc_uncorrected=other))
    e2 = {m: np.hypot(v[:, 0], v[:, 1]) for m, v in res.errors_enu_m.items()}
    e2[f"wls-nc[{other.value}]"] = np.hypot(
        res2.errors_enu_m["wls-nc"][:, 0], res2.errors_enu_m["wls-nc"][:, 1]
    )
    e2[f"wls-nc[{policy.value}]"] = e2.pop("wls-nc")
    wls = e2["wls"]
    ne_ok = np.isfinite(e2["wls-ne"]) & np.isfinite(wls)
    row: dict[str, Any] = {
        "scene": name,
        "seed": seed,
        "epochs": epochs,
        "simulate_s": t_sim,
        "default_policy": policy.value,
        "nlos_fraction": res.metrics.get("satellites", {}).get("nlos_fraction"),
        "mean_2d_m": {m: float(np.nanmean(v)) for m, v in e2.items() if np.any(np.isfinite(v))},
        "wls_max_2d_m": float(np.nanmax(wls)),
        "wls_ne_availability": float(np.mean(np.isfinite(e2["wls-ne"]))),
        "wls_ne_over_wls_same_epochs": (
            float(np.mean(e2["wls-ne"][ne_ok]) / np.mean(wls[ne_ok])) if np.any(ne_ok) else float("nan")
        ),
    }
    mw = row["mean_2d_m"]["wls"]
    row["ratios"] = {m: v / mw for m, v in row["mean_2d_m"].items() if m != "wls"}
    # per-satellite evidence on the epochs wls-ne solves: the LOS satellites it had and their true errors
    terms = _signal_terms(rec_dir / "truth" / "signals.csv")
    table, tow = res.table, res.table.tow_s
    per_sat: dict[str, list[float]] = defaultdict(list)
    ne_epochs = np.flatnonzero(ne_ok)
    for e in ne_epochs:
        for m in range(table.epoch_start[e], table.epoch_start[e + 1]):
            r = terms.get((round(float(tow[e]), 3), str(table.sat[m])))
            if r is None or r["class"] != "los":
                continue
            err = sum(
                float(r[k] or 0.0)
                for k in ("iono_resid_m", "tropo_resid_m", "eph_m", "multipath_m", "noise_m")
            )
            per_sat[str(table.sat[m])].append(err)
    row["wls_ne_los_satellites"] = {
        s: {
            "epochs": len(v),
            "mean_err_m": float(np.mean(v)),
            "rms_err_m": float(np.sqrt(np.mean(np.square(v)))),
        }
        for s, v in sorted(per_sat.items())
    }
    return row


def _print_canyon(row: dict[str, Any]) -> None:
    r, name = row["ratios"], row["scene"]
    regular = name == "canyon-regular"
    ne_target, av_lo, av_hi = (1.5, 0.05, 0.20) if regular else (1.3, 0.25, 0.50)

    def mark(ok: bool) -> str:
        return "ok" if ok else "MISS"

    ne = row["wls_ne_over_wls_same_epochs"]
    av = row["wls_ne_availability"]
    print(
        f"{name} seed {row['seed']} ({row['epochs']} epochs, simulated in {row['simulate_s']:.0f} s, NLOS "
        f"{100 * (row['nlos_fraction'] or 0):.1f} %): wls mean {row['mean_2d_m']['wls']:.1f} m, max "
        f"{row['wls_max_2d_m']:.1f} m [{mark(not regular or row['wls_max_2d_m'] > 60)}]",
        flush=True,
    )
    print(f"  wls-ne / wls on its epochs {ne:.2f} [{mark(ne >= ne_target)}], availability {av:.1%} "
          f"[{mark(av_lo <= av <= av_hi)}]")  # fmt: skip
    for m, v in r.items():
        target = {"fg-nc": 0.6, "window": 0.35}.get(m, 0.85 if m.startswith("wls-nc") else None)
        tag = "" if target is None else f" [{mark(v <= target)}]"
        default = " (default)" if m == f"wls-nc[{row['default_policy']}]" else ""
        print(f"  {m}{default} / wls {v:.2f}{tag}")
    if ne < ne_target and row["wls_ne_los_satellites"]:
        print("  evidence: LOS satellites on the wls-ne epochs (epochs, mean / RMS of their true error [m]):")
        for s, d in row["wls_ne_los_satellites"].items():
            print(f"    {s}: {d['epochs']:4d}  {d['mean_err_m']:6.2f} / {d['rms_err_m']:5.2f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--epochs", type=int, default=300)
    p.add_argument("--regular", default="7301,7302")
    p.add_argument("--irregular", default="7401,7402")
    p.add_argument("--open-sky", default="7501,7502,7503")
    p.add_argument(
        "--out", type=Path, default=None, help="folder for the recordings (default: a temporary one)"
    )
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)

    def seeds(text: str) -> list[int]:
        return [int(x) for x in text.split(",") if x.strip()]

    rows = _open_sky(seeds(a.open_sky), 120)
    out = a.out or Path(tempfile.mkdtemp(prefix="skyfactor_findings_"))
    for name, text in (("canyon-regular", a.regular), ("canyon-irregular", a.irregular)):
        for seed in seeds(text):
            row = _canyon(name, seed, a.epochs, out)
            _print_canyon(row)
            rows.append(row)
    if a.json is not None:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
