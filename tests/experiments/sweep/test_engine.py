"""Sweeps run for real: the process pool and a Dask LocalCluster give the same summary.csv to the last
digit; a sweep killed after some cells loses none of them and the rerun does only the rest."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skyfactor.experiments.sweep import DaskEngine, PoolEngine, load_sweep, run_sweep

SMALL = """
[sweep]
name = "small"
methods = ["wls", "fg", "wls-fde"]
resamples = 500

[[recordings]]
scene = "canyon-regular"
seeds = [1, 2]
epochs = 15
sensors = false

[[recordings]]
scene = "canyon-irregular"
seeds = [1, 2]
epochs = 15
sensors = false
"""
"""2 scenes x 2 seeds x 3 methods: 4 simulation and 12 estimation cells."""


@pytest.fixture(scope="module")
def pool_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The small sweep run on a 2-process pool: (sweep file, sweep folder)."""
    root = tmp_path_factory.mktemp("sweep_pool")
    sweep = root / "small.toml"
    sweep.write_text(SMALL, encoding="utf-8")
    engine = PoolEngine(2)
    try:
        run = run_sweep(load_sweep(sweep), root / "out", engine, progress=False)
    finally:
        engine.close()
    assert run.failed == {} and len(run.ran) == 16 and run.cached == 0
    return sweep, root / "out"


def test_the_pool_sweep_writes_every_cell_and_the_report(pool_sweep: tuple[Path, Path]) -> None:
    _, out = pool_sweep
    man = json.loads((out / "sweep.json").read_text())
    assert len(man["cells"]) == 12 and len(man["simulations"]) == 4
    assert all((out / c["folder"] / "cell.json").is_file() for c in man["cells"])
    rows = (out / "summary.csv").read_text().splitlines()
    assert len(rows) == 1 + 12 and rows[0].startswith(
        "recording,point,settings,method,status,error,mean_2d_m"
    )
    assert sum(",ok," in r for r in rows) == 12
    # every method but the baseline is compared with it, on every recording
    assert sum(r.endswith((",win", ",tie", ",loss")) for r in rows) == 8
    report = (out / "report.md").read_text()
    assert "moving-block bootstrap" in report and "| fg |" in report
    assert len(list((out / "figures").glob("cdf_*_p0.png"))) == 4
    assert not list(out.rglob(".partial-*"))


def test_a_rerun_skips_every_finished_cell(
    pool_sweep: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    sweep, out = pool_sweep
    before = (out / "summary.csv").read_text()
    engine = PoolEngine(1)
    try:
        run = run_sweep(load_sweep(sweep), out, engine, progress=True)
    finally:
        engine.close()
    assert run.cached == 16 and run.ran == [] and run.failed == {}
    assert "16/16" in capsys.readouterr().err  # the progress bar counts cells, the finished ones too
    assert (out / "summary.csv").read_text() == before


def test_dask_local_cluster_gives_the_same_summary_to_the_last_digit(
    pool_sweep: tuple[Path, Path], tmp_path: Path
) -> None:
    pytest.importorskip("distributed", reason="Dask distributed not installed (pip install -e '.[cluster]')")
    sweep, out_pool = pool_sweep
    engine = DaskEngine(None, 2)  # a real distributed.LocalCluster with 2 worker processes
    try:
        run = run_sweep(load_sweep(sweep), tmp_path / "dask", engine, progress=False)
    finally:
        engine.close()
    assert run.engine == "dask" and run.failed == {} and len(run.ran) == 16
    assert (tmp_path / "dask" / "summary.csv").read_text() == (out_pool / "summary.csv").read_text()


def test_a_killed_sweep_loses_no_finished_cell_and_the_rerun_does_only_the_rest(
    pool_sweep: tuple[Path, Path], tmp_path: Path
) -> None:
    _, out_pool = pool_sweep
    man = json.loads((out_pool / "sweep.json").read_text())
    dataset = out_pool / man["simulations"][0]["folder"] / "dataset.toml"
    sweep = tmp_path / "kill.toml"
    sweep.write_text(
        f'[sweep]\nmethods = ["wls", "fg", "wls-fde"]\nresamples = 200\n\n[[recordings]]\ndataset = "{dataset}"\n'
        '\n[settings]\n"wls.elev_mask_deg" = [5.0, 10.0, 15.0, 20.0]\n',
        encoding="utf-8",
    )
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "skyfactor", "sweep", str(sweep), "--out", str(out), "--workers", "1", "-q"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and len(list(out.glob("cells/*/cell.json"))) < 3:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker, at once
        proc.wait()
    finished = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("cells/*/cell.json")}
    assert 3 <= len(finished) < 12
    engine = PoolEngine(1)
    try:
        run = run_sweep(load_sweep(sweep), out, engine, progress=False)
    finally:
        engine.close()
    assert run.cached == len(finished) and len(run.ran) == 12 - len(finished) and run.failed == {}
    assert {
        p.parent.name: p.stat().st_mtime_ns
        for p in out.glob("cells/*/cell.json")
        if p.parent.name in finished
    } == finished
    assert len(list(out.glob("cells/*/cell.json"))) == 12 and not list(out.rglob(".partial-*"))
    rows = (out / "summary.csv").read_text().splitlines()
    assert sum(",ok," in r for r in rows) == 12


def test_a_failing_cell_is_recorded_and_the_others_go_on(
    pool_sweep: tuple[Path, Path], tmp_path: Path
) -> None:
    _, out_pool = pool_sweep
    man = json.loads((out_pool / "sweep.json").read_text())
    good = out_pool / man["simulations"][0]["folder"]
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in ("dataset.toml", "nav.rnx"):
        (broken / f).write_bytes((good / f).read_bytes())
    (broken / "truth").mkdir()
    (broken / "truth" / "trajectory.csv").write_bytes((good / "truth" / "trajectory.csv").read_bytes())
    (broken / "truth" / "signals.csv").write_bytes((good / "truth" / "signals.csv").read_bytes())
    (broken / "obs.rnx").write_text("not a RINEX file\n")
    sweep = tmp_path / "fail.toml"
    sweep.write_text(
        f'[sweep]\nmethods = ["wls"]\nresamples = 200\n\n[[recordings]]\ndataset = "{good / "dataset.toml"}"\n'
        f'name = "good"\n\n[[recordings]]\ndataset = "{broken / "dataset.toml"}"\nname = "broken"\n',
        encoding="utf-8",
    )
    engine = PoolEngine(1)
    try:
        run = run_sweep(load_sweep(sweep), tmp_path / "out", engine, progress=False)
    finally:
        engine.close()
    assert len(run.ran) == 1 and len(run.failed) == 1
    ((key, error),) = run.failed.items()
    assert "obs.rnx" in error
    assert json.loads((tmp_path / "out" / "failed" / f"{key}.json").read_text())["error"] == error
    rows = (tmp_path / "out" / "summary.csv").read_text().splitlines()
    assert rows[1].startswith("good,0,defaults,wls,ok,") and rows[2].startswith(
        "broken,0,defaults,wls,failed,"
    )


def test_skyfactor_report_rebuilds_the_sweep_report(
    pool_sweep: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    from skyfactor.experiments.cli import main

    _, out = pool_sweep
    summary = (out / "summary.csv").read_text()
    (out / "summary.csv").unlink()
    assert main(["report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed == (out / "report.md").read_text() and printed.startswith("# Sweep small")
    assert "## Win / tie / loss against wls across recordings" in printed
    assert (out / "summary.csv").read_text() == summary  # the same numbers from the same cell folders


def test_a_killed_pool_worker_is_replaced_and_every_cell_finishes(
    pool_sweep: tuple[Path, Path], tmp_path: Path
) -> None:
    import threading

    _, out_pool = pool_sweep
    man = json.loads((out_pool / "sweep.json").read_text())
    dataset = out_pool / man["simulations"][1]["folder"] / "dataset.toml"
    sweep = tmp_path / "worker.toml"
    sweep.write_text(
        f'[sweep]\nmethods = ["wls", "wls-fde"]\nresamples = 200\n\n[[recordings]]\ndataset = "{dataset}"\n'
        '\n[settings]\n"wls.elev_mask_deg" = [5.0, 10.0, 15.0]\n',
        encoding="utf-8",
    )
    out = tmp_path / "out"
    engine = PoolEngine(1)
    pids = list(engine._pool._processes)  # the worker this test's pool started
    killed: list[int] = []

    def kill_after_first_cell() -> None:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and not list(out.glob("cells/*/cell.json")):
            time.sleep(0.02)
        os.kill(pids[0], signal.SIGKILL)
        killed.append(pids[0])

    killer = threading.Thread(target=kill_after_first_cell)
    killer.start()
    try:
        run = run_sweep(load_sweep(sweep), out, engine, progress=False)
    finally:
        killer.join()
        engine.close()
    assert killed and engine._restarts == 1 and run.failed == {}  # the pool was restarted once
    assert len(list(out.glob("cells/*/cell.json"))) == 6 and not list(out.rglob(".partial-*"))
