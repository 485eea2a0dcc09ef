"""Check that a code change leaves every estimator output bit-identical: write the output sets, then diff them.

``python benchmarks/check_identical.py produce OUT_DIR [--tree TREE] [--sim DIR]`` runs ``skyfactor spp``
(WLS, per-epoch graph, sliding window; ``.pos`` and ``--csv``) on the three real recordings (Hong Kong 2019
G,C,E and G; Nagoya rover G,C,E and G,R,C,E; GSI 0759) and, with ``--sim``, ``skyfactor run --methods all``
on a simulated recording, with the source tree ``TREE`` first on ``PYTHONPATH`` (default: this checkout), so
an old commit checked out as a worktree (``git worktree add /tmp/base HEAD``) can be run with the same
interpreter. ``python benchmarks/check_identical.py compare BASE_DIR NEW_DIR`` compares the two sets byte for
byte: every ``.pos`` (less the header line naming the program run time and files), every spp ``.csv``, and
for ``run`` the columns of ``epochs.csv`` that hold estimator outputs (epoch, method, status, position), so a
metrics column added meanwhile by someone else does not count as a difference. Exit status 0 when identical,
1 with the differing files and first lines otherwise. Skips the recordings that are absent.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
from pathlib import Path

from skyfactor.experiments.datasets.data_root import data_root

ROOT = data_root()
HK = ROOT / "hk_tst_20190428_ublox_kinematic"
NAGOYA = ROOT / "nagoya_static_20240624_mosaicx5"
GSI = ROOT / "gsi0759_20050402_gps_static"
RECORDINGS: dict[str, tuple[Path, tuple[Path, ...], str]] = {
    "hk_gce": (HK / "COM3_190428_124409.obs", (HK / "hksc1180.19n", HK / "hksc1180.19b"), "G,C,E"),
    "hk_g": (HK / "COM3_190428_124409.obs", (HK / "hksc1180.19n", HK / "hksc1180.19b"), "G"),
    "nagoya_gce": (NAGOYA / "rover.obs", (NAGOYA / "base.nav",), "G,C,E"),
    "nagoya_grce": (NAGOYA / "rover.obs", (NAGOYA / "base.nav",), "G,R,C,E"),
    "gsi": (GSI / "07590920.05o", (GSI / "07590920.05n",), "G"),
}
ESTIMATORS = ("wls", "graph", "window")
EPOCH_COLUMNS = ("week", "tow", "method", "status", "x_m", "y_m", "z_m", "lat_deg", "lon_deg", "h_m")
"""Columns of a result folder's ``epochs.csv`` compared (those present in both files)."""


def run_skyfactor(tree: Path, args: list[str]) -> None:
    """Run ``python -m skyfactor ARGS`` from ``tree`` (a failure raises). The working directory is ``tree``
    too: ``python -m`` puts it first on ``sys.path``, before ``PYTHONPATH``, so run from another checkout
    it would import that checkout's package instead."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    subprocess.run(
        [sys.executable, "-m", "skyfactor", *args], check=True, env=env, cwd=tree, stderr=subprocess.DEVNULL
    )


def produce(out: Path, tree: Path, sim: Path | None) -> None:
    """Write every output set into ``out`` (one file per recording, estimator and format)."""
    out, tree = out.resolve(), tree.resolve()
    sim = None if sim is None else sim.resolve()
    out.mkdir(parents=True, exist_ok=True)
    for name, (obs, navs, systems) in RECORDINGS.items():
        if not obs.exists():
            print(f"skip {name}: {obs} absent")
            continue
        for est in ESTIMATORS:
            stem = out / f"{name}_{est}"
            ecef = ["--ecef"] if est != "graph" else []  # the graph's .pos in lat/lon/h, the others in ECEF
            run_skyfactor(tree, ["spp", str(obs), *map(str, navs), "-o", f"{stem}.pos", "--csv", f"{stem}.csv",
                                 "--systems", systems, "--estimator", est, "-q", *ecef])  # fmt: skip
            print(f"{name} {est}: written")
    if sim is not None:
        run_skyfactor(tree, ["run", str(sim / "dataset.toml"), "--out", str(out / "sim_run"), "--methods", "all",
                             "--no-plots", "-q"])  # fmt: skip
        print("sim run: written")


def pos_lines(path: Path) -> list[str]:
    """The lines of a ``.pos`` file that depend on the inputs and the estimator (not the run's own header)."""
    text = path.read_text().splitlines()
    return [line for line in text if not line.startswith(("% program", "% inp file", "% obs start"))]


def epoch_rows(path: Path) -> list[tuple[str, ...]]:
    """The estimator-output columns of a result folder's ``epochs.csv``, one tuple per row."""
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    cols = [c for c in EPOCH_COLUMNS if rows and c in rows[0]]
    return [tuple(r[c] for c in cols) for r in rows]


def compare(base: Path, new: Path) -> int:
    """Print every difference between two output sets; 0 when identical, 1 otherwise."""
    differ = 0
    names = sorted(p.name for p in base.iterdir() if p.suffix in (".pos", ".csv"))
    for name in names:
        a, b = base / name, new / name
        if not b.exists():
            print(f"{name}: missing in {new}")
            differ += 1
            continue
        la, lb = (pos_lines(a), pos_lines(b)) if a.suffix == ".pos" else (a.read_bytes(), b.read_bytes())
        if la != lb:
            differ += 1
            print(f"{name}: DIFFERS")
            if isinstance(la, list) and isinstance(lb, list):
                first = next((i for i, (x, y) in enumerate(zip(la, lb, strict=False)) if x != y), None)
                if first is not None:
                    print(f"  line {first}: {la[first]!r}\n       vs {lb[first]!r}")
        else:
            print(f"{name}: identical")
    run_a, run_b = base / "sim_run" / "epochs.csv", new / "sim_run" / "epochs.csv"
    if run_a.exists():
        same = run_b.exists() and epoch_rows(run_a) == epoch_rows(run_b)
        differ += not same
        print(f"sim_run/epochs.csv: {'identical' if same else 'DIFFERS'} ({len(epoch_rows(run_a))} rows)")
    print(f"{len(names) + run_a.exists()} sets compared, {differ} differ")
    return 1 if differ else 0


def main() -> int:
    """Command line: ``produce OUT [--tree T] [--sim DIR]`` or ``compare BASE NEW``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    pp = sub.add_parser("produce")
    pp.add_argument("out", type=Path)
    pp.add_argument("--tree", type=Path, default=Path(__file__).resolve().parents[1])
    pp.add_argument("--sim", type=Path, default=None, help="a simulated recording (folder with dataset.toml)")
    pc = sub.add_parser("compare")
    pc.add_argument("base", type=Path)
    pc.add_argument("new", type=Path)
    a = p.parse_args()
    if a.cmd == "produce":
        produce(a.out, a.tree, a.sim)
        return 0
    return compare(a.base, a.new)


if __name__ == "__main__":
    sys.exit(main())
