"""Running a sweep's cells: on a local process pool (standard library) or on Dask distributed.

:func:`run_sweep` lists the cells (:mod:`.cells`), skips the finished ones, submits the simulations first and
each estimation cell as soon as the recording it needs exists, counts cells on a progress bar, records
failing cells and goes on, and writes the report (:mod:`.report`) at the end.

Engines (:class:`Engine`):

- :class:`PoolEngine`: :class:`concurrent.futures.ProcessPoolExecutor` with ``workers`` processes (spawned,
  BLAS limited to one thread each, as Dask's workers are, so every engine computes the same numbers). A
  worker that dies (killed, out of memory) breaks the pool: the pool is restarted and the unfinished cells
  submitted again, at most :data:`POOL_RESTARTS` times.
- :class:`DaskEngine`: a ``distributed.Client`` on a running scheduler (``--scheduler tcp://host:8786``) or on
  a ``LocalCluster`` it starts (``--cluster local``). The scheduler must answer within
  :data:`CONNECT_TIMEOUT_S`. The sweep folder must be on a file system every worker can write to.

Each cell writes its own folder in the worker; the driver only passes cell descriptions and reads back a
small status dictionary.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ...errors import ConfigError
from .cells import (
    EstimationCell,
    SimulationCell,
    cell_done,
    estimation_cells,
    execute_estimation,
    execute_simulation,
    simulation_cells,
)
from .spec import SweepSpec

__all__ = [
    "CONNECT_TIMEOUT_S",
    "POOL_RESTARTS",
    "DaskEngine",
    "Engine",
    "PoolEngine",
    "SweepRun",
    "make_engine",
    "run_sweep",
]

CONNECT_TIMEOUT_S = 5.0
"""Seconds a Dask scheduler has to answer before the sweep stops with an error."""
POOL_RESTARTS = 3
"""Times the process pool is restarted after a worker died, before the remaining cells are failed."""
_SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class Engine(Protocol):
    """Where cells run: ``submit`` a function call, ``wait`` for the first to finish."""

    name: str
    """``pool`` or ``dask``."""

    def submit(self, fn: Callable[..., dict[str, Any]], *args: Any) -> Any:
        """Start ``fn(*args)``; returns a future."""
        ...

    def wait(self, futures: set[Any]) -> tuple[set[Any], set[Any]]:
        """Block until at least one of ``futures`` is done; ``(done, not_done)``."""
        ...

    def result(self, future: Any) -> dict[str, Any]:
        """The finished future's value (raises what the call raised)."""
        ...

    def restart(self) -> bool:
        """After a lost worker: make the engine usable again; False when it cannot (give up)."""
        ...

    def close(self) -> None:
        """Release workers."""
        ...


@contextlib.contextmanager
def _environ(values: dict[str, str]) -> Iterator[None]:
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class PoolEngine:
    """A local process pool (module docstring)."""

    name = "pool"

    def __init__(self, workers: int) -> None:
        import multiprocessing

        self.workers = workers
        self._context = multiprocessing.get_context("spawn")
        self._restarts = 0
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        with _environ(_SINGLE_THREAD_ENV):  # the spawned workers inherit it
            pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=self._context)
            # start the workers now, while the environment holds
            for f in [pool.submit(os.getpid) for _ in range(self.workers)]:
                f.result()
        return pool

    def submit(self, fn: Callable[..., dict[str, Any]], *args: Any) -> Any:
        return self._pool.submit(fn, *args)

    def wait(self, futures: set[Any]) -> tuple[set[Any], set[Any]]:
        done, rest = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        return set(done), set(rest)

    def result(self, future: Any) -> dict[str, Any]:
        return dict(future.result())

    def restart(self) -> bool:
        self._pool.shutdown(wait=False, cancel_futures=True)
        if self._restarts >= POOL_RESTARTS:
            return False
        self._restarts += 1
        self._pool = self._new_pool()
        return True

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskEngine:
    """Dask distributed (module docstring)."""

    name = "dask"

    def __init__(self, scheduler: str | None, workers: int) -> None:
        try:
            import distributed
        except ImportError:
            raise ConfigError(
                "Dask distributed is not installed; pip install -e '.[cluster]' (or run without "
                "--scheduler / --cluster to use the local process pool)"
            ) from None
        self._distributed = distributed
        self._cluster: Any = None
        if scheduler is None:
            self._cluster = distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            address: Any = self._cluster
        else:
            address = scheduler
        try:
            self._client = distributed.Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError) as exc:
            self.close()
            raise ConfigError(
                f"--scheduler {scheduler}: no Dask scheduler answered within {CONNECT_TIMEOUT_S:g} s "
                f"({type(exc).__name__}); start one (dask scheduler, then dask worker {scheduler}) or check "
                "the address"
            ) from None

    def submit(self, fn: Callable[..., dict[str, Any]], *args: Any) -> Any:
        return self._client.submit(fn, *args, pure=False)

    def wait(self, futures: set[Any]) -> tuple[set[Any], set[Any]]:
        res = self._distributed.wait(list(futures), return_when="FIRST_COMPLETED")
        return set(res.done), set(res.not_done)

    def result(self, future: Any) -> dict[str, Any]:
        return dict(future.result())

    def restart(self) -> bool:
        return False  # the scheduler already retried the cell on other workers

    def close(self) -> None:
        if getattr(self, "_client", None) is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_engine(workers: int, scheduler: str | None = None, cluster: str | None = None) -> Engine:
    """The engine for the command line's options (``--scheduler ADDRESS`` / ``--cluster local`` / neither)."""
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if scheduler is not None and cluster is not None:
        raise ConfigError("give --scheduler or --cluster, not both")
    if scheduler is not None:
        if "://" not in scheduler:
            raise ConfigError(f"--scheduler {scheduler!r}: expected an address such as tcp://host:8786")
        return DaskEngine(scheduler, workers)
    if cluster is not None:
        if cluster != "local":
            raise ConfigError(f"--cluster {cluster!r}: only 'local' is known (or give --scheduler ADDRESS)")
        return DaskEngine(None, workers)
    return PoolEngine(workers)


@dataclass
class SweepRun:
    """What :func:`run_sweep` did."""

    out_dir: Path
    """The sweep folder."""
    engine: str
    """Engine name."""
    total: int
    """Cells (simulations and estimations)."""
    cached: int
    """Cells already finished before this run (skipped)."""
    ran: list[str] = field(default_factory=list)
    """Keys of the cells this run finished."""
    failed: dict[str, str] = field(default_factory=dict)
    """Key -> error of the cells that failed."""
    seconds: float = 0.0
    """Wall time [s]."""
    cell_seconds: dict[str, float] = field(default_factory=dict)
    """Key -> wall time of the cell inside its worker [s]."""
    cell_cpu_s: dict[str, float] = field(default_factory=dict)
    """Key -> CPU time of the cell inside its worker [s]."""


def _bar(total: int, initial: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="sweep", unit="cell", file=sys.stderr, dynamic_ncols=True)


def run_sweep(
    spec: SweepSpec, out_dir: str | Path, engine: Engine, *, progress: bool = True, report: bool = True
) -> SweepRun:
    """Run every unfinished cell of ``spec`` on ``engine`` into ``out_dir`` and write the sweep report.

    Finished cells (their ``cell.json`` holds their key) are skipped; a failing cell is recorded in
    ``DIR/failed/`` and the others go on (the estimation cells of a failed simulation fail with it). Ctrl-C
    stops submitting and lets no half-written cell folder look finished.
    """
    from .report import write_manifest, write_sweep_report

    out = Path(out_dir)
    t0 = time.perf_counter()
    sims = simulation_cells(spec, out)
    ests = estimation_cells(spec, out, sims)
    write_manifest(spec, out, sims, ests)
    all_cells: list[SimulationCell | EstimationCell] = [*sims, *ests]
    done_keys = {c.key for c in all_cells if cell_done(c.folder, c.key)}
    run = SweepRun(out, engine.name, len(sims) + len(ests), len(done_keys))
    bar = _bar(run.total, run.cached, progress)
    waiting: dict[str, list[EstimationCell]] = {}
    todo_sims = [s for s in sims if s.key not in done_keys]
    todo_ests = [e for e in ests if e.key not in done_keys]
    ready: list[SimulationCell | EstimationCell] = list(todo_sims)
    for e in todo_ests:
        if e.needs is not None and e.needs not in done_keys:
            waiting.setdefault(e.needs, []).append(e)
        else:
            ready.append(e)
    in_flight: dict[Any, SimulationCell | EstimationCell] = {}

    def submit(cell: SimulationCell | EstimationCell) -> None:
        fn = execute_simulation if isinstance(cell, SimulationCell) else execute_estimation
        in_flight[engine.submit(fn, cell, str(out))] = cell

    def finish(cell: SimulationCell | EstimationCell, status: dict[str, Any]) -> None:
        if status.get("ok"):
            run.ran.append(cell.key)
            run.cell_seconds[cell.key] = float(status.get("seconds", 0.0))
            run.cell_cpu_s[cell.key] = float(status.get("cpu_s", 0.0))
            for e in waiting.pop(cell.key, []) if isinstance(cell, SimulationCell) else []:
                submit(e)
        else:
            run.failed[cell.key] = str(status.get("error", "failed"))
            for e in waiting.pop(cell.key, []) if isinstance(cell, SimulationCell) else []:
                run.failed[e.key] = f"its recording {e.recording} failed to simulate"
                if bar is not None:
                    bar.update(1)
        if bar is not None:
            bar.update(1)
            if run.failed:
                bar.set_postfix_str(f"{len(run.failed)} failed")

    try:
        for cell in ready:
            submit(cell)
        while in_flight:
            done, _ = engine.wait(set(in_flight))
            broken = False
            for fut in done:
                cell = in_flight.pop(fut)
                try:
                    status = engine.result(fut)
                except cf.process.BrokenProcessPool:
                    broken = True
                    in_flight[fut] = cell  # resubmitted below
                    continue
                except Exception as exc:  # a worker lost (Dask: KilledWorker), or the engine itself
                    status = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
                finish(cell, status)
            if broken:
                lost = list(in_flight.values())
                in_flight.clear()
                if engine.restart():
                    for cell in lost:
                        submit(cell)
                else:
                    for cell in lost:
                        finish(cell, {"ok": False, "error": "a worker process died while running it"})
    finally:
        if bar is not None:
            bar.close()
    run.seconds = time.perf_counter() - t0
    if report:
        write_sweep_report(out)
    return run
