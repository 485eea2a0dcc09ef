"""Benchmark: ``skyfactor spp`` against RTKLIB's ``rnx2rtkp`` on the Hong Kong 2019 recording, side by side.

Targets: issue 2, median wall time of ``skyfactor spp`` <= 1.0 s on the 2-core reference machine; issue 12,
``skyfactor spp`` <= 3 x ``rnx2rtkp`` with the same options, timed interleaved in one run (process start to
files written for both):

    skyfactor spp OBS NAV... -o X.pos --ecef --systems G,C,E --elev-mask-deg 15 --weighting rtklib
    rnx2rtkp -x 0 -p 0 -f 1 -m 15 -sys G,C,E -e -o Y.pos OBS NAV...      (progress on stderr discarded)

Usage: ``python benchmarks/bench_spp.py [--runs N] [--estimator wls|graph|window] [--no-importtime]
[--bytecode cache|env]``. Prints both medians (min, max), skyfactor's CPU time (user + system of the child,
median), their ratio, the load average before and after (the machine is shared: a ratio or a CPU time measured
under load is the figure to trust, not the absolute wall times), and the ``python -X importtime`` breakdown of
the spp start-up (top 15 by cumulative time). ``--bytecode cache`` (default) lets the timed processes use a
bytecode cache (in a temporary ``PYTHONPYCACHEPREFIX``, warmed by an untimed run), as an installed package
has; ``env`` keeps the environment as it is (with ``PYTHONDONTWRITEBYTECODE=1`` every run compiles every
module from source, 0.1-0.3 s more). Without ``rnx2rtkp`` on PATH it says so (install:
``apt-get install rtklib``) and times skyfactor alone; without the recording it skips.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from skyfactor.experiments.datasets.data_root import data_root

HK = data_root() / "hk_tst_20190428_ublox_kinematic"
OBS = HK / "COM3_190428_124409.obs"
NAVS = (HK / "hksc1180.19n", HK / "hksc1180.19b")
N_EPOCHS = 1760
RATIO_MAX = 3.0
"""Issue 12: skyfactor spp may take at most this many times rnx2rtkp's wall time."""
SPP_TARGET_S = 1.0
"""Issue 2: median wall time of skyfactor spp on the reference machine [s]."""
_MAIN = "import sys; from skyfactor.experiments.cli import main; sys.exit(main())"


def skyfactor_cmd(out_pos: str, estimator: str = "wls") -> list[str]:
    """The ``skyfactor spp`` command line timed (run through this interpreter, as the console script does)."""
    cmd = [sys.executable, "-c", _MAIN, "spp", str(OBS), *map(str, NAVS), "-o", out_pos, "--ecef",
           "--systems", "G,C,E", "--elev-mask-deg", "15", "--weighting", "rtklib"]  # fmt: skip
    return cmd if estimator == "wls" else [*cmd, "--estimator", estimator]


def rnx2rtkp_cmd(exe: str, out_pos: str) -> list[str]:
    """RTKLIB's command line with the same options: single point, L1, 15 deg mask, G+C+E, ECEF output."""
    return [exe, "-x", "0", "-p", "0", "-f", "1", "-m", "15", "-sys", "G,C,E", "-e", "-o", out_pos,
            str(OBS), *map(str, NAVS)]  # fmt: skip


def timed_s(cmd: list[str], env: dict[str, str] | None = None, cpu: list[float] | None = None) -> float:
    """Wall time [s] of one run of ``cmd`` (stdout and stderr discarded; a failure raises); with ``cpu``, the
    child's user + system CPU time [s] is appended to it."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if cpu is not None:
        cpu.append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
    return wall


def load_average() -> str:
    """The 1, 5 and 15 minute load averages and the core count, as one string."""
    a1, a5, a15 = os.getloadavg()
    return f"{a1:.2f} {a5:.2f} {a15:.2f} ({os.cpu_count()} cores)"


def importtime_top(cmd: list[str], n: int = 15) -> tuple[float, list[tuple[float, float, str]]]:
    """All import time [s] of ``cmd`` (a ``python -c`` command line) and its ``n`` imports with the largest
    cumulative time, as ``(cumulative_s, self_s, module)`` (indented by depth), from one run under
    ``python -X importtime``."""
    proc = subprocess.run([cmd[0], "-X", "importtime", *cmd[1:]], check=True, capture_output=True, text=True)
    rows = []
    for line in proc.stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        self_us, cum_us, name = line.removeprefix("import time:").split("|", 2)
        rows.append((int(cum_us) * 1e-6, int(self_us) * 1e-6, name.rstrip()))
    total_s = sum(cum for cum, _, name in rows if not name.startswith("  "))  # top-level imports
    rows.sort(key=lambda r: r[0], reverse=True)
    return total_s, rows[:n]


def _stats(times: list[float]) -> str:
    return f"median {statistics.median(times):.3f} s (min {min(times):.3f}, max {max(times):.3f})"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=7, help="timed runs of each program (default: %(default)s)")
    ap.add_argument("--estimator", default="wls", choices=("wls", "graph", "window"))
    ap.add_argument("--no-importtime", action="store_true", help="skip the import-time breakdown")
    ap.add_argument(
        "--bytecode", default="cache", choices=("cache", "env"),
        help="cache: the timed runs use a bytecode cache (default); env: as the environment says",
    )  # fmt: skip
    args = ap.parse_args()
    if args.runs < 1:
        ap.error(f"--runs must be >= 1, got {args.runs}")
    if not OBS.exists():
        print(f"skipped: {OBS} not found (set SKYFACTOR_DATA to the folder holding the real recordings)")
        return 0
    rtk = shutil.which("rnx2rtkp")
    if rtk is None:
        print("rnx2rtkp: not on PATH, skyfactor timed alone (install RTKLIB: apt-get install rtklib)")
    t_sky: list[float] = []
    c_sky: list[float] = []
    t_rtk: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        sky = skyfactor_cmd(f"{tmp}/sky.pos", args.estimator)
        ref = None if rtk is None else rnx2rtkp_cmd(rtk, f"{tmp}/rtk.pos")
        env = dict(os.environ)
        if args.bytecode == "cache":
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            env["PYTHONPYCACHEPREFIX"] = f"{tmp}/pycache"
        timed_s(sky, env)  # warm the page cache and the bytecode cache; not counted
        if ref is not None:
            timed_s(ref)
        load_before = load_average()
        for _ in range(args.runs):  # interleaved, so both see the same load
            t_sky.append(timed_s(sky, env, c_sky))
            if ref is not None:
                t_rtk.append(timed_s(ref))
        load_after = load_average()
        imports_s, top = (0.0, []) if args.no_importtime else importtime_top(sky)
    med_sky = statistics.median(t_sky)
    print(f"HK 2019, {N_EPOCHS} epochs, {args.runs} interleaved runs each")
    print(f"load average before: {load_before}; after: {load_after}")
    print(f"skyfactor spp ({args.estimator}): {_stats(t_sky)} = {N_EPOCHS / med_sky:.0f} epochs/s; "
          f"issue-2 target <= {SPP_TARGET_S:.1f} s: {'met' if med_sky <= SPP_TARGET_S else 'NOT met'}")  # fmt: skip
    print(f"skyfactor spp CPU time (user + system): median {statistics.median(c_sky):.3f} s "
          f"(min {min(c_sky):.3f}); bytecode: {args.bytecode}")  # fmt: skip
    if t_rtk:
        med_rtk = statistics.median(t_rtk)
        ratio = med_sky / med_rtk
        print(f"rnx2rtkp:             {_stats(t_rtk)}")
        print(f"ratio skyfactor / rnx2rtkp: {ratio:.2f} x; issue-12 target <= {RATIO_MAX:.0f} x: "
              f"{'met' if ratio <= RATIO_MAX else 'NOT met'}")  # fmt: skip
    if top:
        print(f"python -X importtime: {imports_s:.3f} s of imports in all; top 15 cumulative [s] (self [s]):")
        for cum_s, self_s, name in top:
            print(f"  {cum_s:7.3f}  ({self_s:6.3f})  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
