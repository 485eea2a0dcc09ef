"""Covariance honesty of ``wls`` and ``window``: 95 % ellipse coverage and mean NEES (2D) per recording.

Runs on the shared real recordings (HK 2019 G+C+E and G, Nagoya G+R+C+E, GSI 0759 G; their dataset files are
written to a temporary folder with ``$SKYFACTOR_DATA/`` paths) and on any ``dataset.toml`` given (e.g. a
recording of ``skyfactor simulate canyon-regular --out DIR --no-sensors``). Nothing is tuned on truth: the
window's ``correlated`` covariance takes its parameters from each recording's own WLS residuals. Prints
horizontal RMS, coverage and mean NEES for ``--covariance`` (default both ``smoother`` and ``correlated``)
and the CPU time of the window (``time.process_time``: the machine is shared).

Usage: ``python benchmarks/eval_covariance.py [DATASET.toml ...] [--no-real] [--covariance smoother]``
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

REAL = {
    "hk_gce": ("hk_tst_20190428_ublox_kinematic", "COM3_190428_124409.obs", ["hksc1180.19n", "hksc1180.19b"],
               ["G", "C", "E"], 'format = "week_tow_llh_csv"\npath = "$SKYFACTOR_DATA/{d}/groundTruth_TST.csv"'),
    "hk_g": ("hk_tst_20190428_ublox_kinematic", "COM3_190428_124409.obs", ["hksc1180.19n"], ["G"],
             'format = "week_tow_llh_csv"\npath = "$SKYFACTOR_DATA/{d}/groundTruth_TST.csv"'),
    "nagoya_grce": ("nagoya_static_20240624_mosaicx5", "rover.obs", ["base.nav"], ["G", "R", "C", "E"],
                    'format = "static_llh"\nllh = [35.13469901, 136.97757549, 104.8626]'),
    "gsi0759": ("gsi0759_20050402_gps_static", "07590920.05o", ["07590920.05n"], ["G"],
                'format = "static_ecef"\nxyz = [-3976219.5082, 3382372.5671, 3652512.9849]'),
}  # fmt: skip


def _real_tomls(folder: Path) -> list[Path]:
    from skyfactor.experiments.datasets.data_root import data_root

    out = []
    for name, (d, obs, navs, systems, truth) in REAL.items():
        if not (data_root() / d).exists():
            print(f"{name}: skipped ({data_root() / d} not found)")
            continue
        nav = ", ".join(f'"$SKYFACTOR_DATA/{d}/{n}"' for n in navs)
        sys_list = ", ".join(f'"{s}"' for s in systems)
        text = (
            f'[dataset]\nname = "{name}"\nobs = "$SKYFACTOR_DATA/{d}/{obs}"\nnav = [{nav}]\n'
            f"systems = [{sys_list}]\n[truth]\n{truth.format(d=d)}\n"
        )
        p = folder / f"{name}.toml"
        p.write_text(text)
        out.append(p)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("datasets", nargs="*", type=Path)
    ap.add_argument("--no-real", action="store_true")
    ap.add_argument("--covariance", choices=["smoother", "correlated"], action="append")
    args = ap.parse_args()

    from skyfactor.estimation.window import WindowCovariance, WindowSettings, run_window
    from skyfactor.estimation.wls import solve_wls
    from skyfactor.experiments.datasets import load_dataset
    from skyfactor.experiments.datasets.truth import read_truth
    from skyfactor.experiments.results import metrics as mx
    from skyfactor.experiments.spp import load_rinex

    kinds = [WindowCovariance(c) for c in (args.covariance or ["smoother", "correlated"])]
    with tempfile.TemporaryDirectory() as tmp:
        paths = ([] if args.no_real else _real_tomls(Path(tmp))) + list(args.datasets)
        for path in paths:
            cfg = load_dataset(path)
            if cfg.truth is None:
                print(f"{cfg.name}: skipped (no truth)")
                continue
            _, nav, table = load_rinex(cfg.obs, cfg.nav, cfg.systems)
            p_true, has = read_truth(cfg.truth).at_epochs(table.week, table.tow_s)
            wls_settings = dataclasses.replace(WindowSettings().wls, systems=tuple(cfg.systems))
            sols = {"wls": solve_wls(table, nav.iono_gps, wls_settings, iono_bds=nav.iono_bds)}
            for kind in kinds:
                ws = WindowSettings(wls=wls_settings, covariance=kind)
                t0 = time.process_time()
                res = run_window(table, nav.iono_gps, ws, iono_bds=nav.iono_bds)
                cpu = time.process_time() - t0
                sols[f"window/{kind.value}"] = res.solution
                noise = res.noise
                tuned = (
                    ""
                    if noise is None
                    else f" s2 {noise.variance_factor:.2f} tau {noise.correlation_time_s:.1f}s"
                )
                print(
                    f"{cfg.name}: window/{kind.value} cpu {cpu:.1f} s ({table.n_epochs / cpu:.0f} epochs/s){tuned}"
                )
            for key, s in sols.items():
                err = mx.enu_errors(s.p_ecef_m, p_true)
                pm = mx.positioning_metrics(err, has, s.ok)
                cm = mx.consistency_metrics(err, mx.enu_covariances(s.cov_ecef_m2, s.p_ecef_m), has, s.ok)
                print(
                    f"  {key:<20} hRMS {pm['rms_2d_m']:7.2f} m  mean 2D {pm['mean_2d_m']:7.2f} m  "
                    f"availability {pm['availability']:.3f}  coverage95 {cm['coverage_95_2d']:.3f}  "
                    f"mean NEES {cm['mean_nees_2d']:.2f}"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
