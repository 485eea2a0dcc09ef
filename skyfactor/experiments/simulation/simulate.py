"""The driver: simulate a scene and write it as a recording (:class:`.simulator.Simulator`, then
:func:`.recording.write_recording`). Nothing in the simulator imports this module."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from .gnss_sim import error_budget
from .recording import write_recording
from .scene import Scene
from .simulator import Simulator

__all__ = ["SimulationResult", "simulate"]


@dataclass(frozen=True)
class SimulationResult:
    """What :func:`simulate` wrote and measured."""

    out_dir: Path
    """The recording folder."""
    files: dict[str, Path]
    """Role (``obs``, ``nav``, ``bag``, ``trajectory``, ``signals``, ``dataset``) -> path."""
    epochs: int
    """GNSS epochs."""
    stats: dict[str, float]
    """Signal statistics over received satellites (``received_mean``, ``los_mean``, ``nlos_mean``,
    ``nlos_fraction``, ``min_los``, ``max_los``)."""
    timing_s: dict[str, float] = field(default_factory=dict)
    """Wall time per stage [s]."""
    size_bytes: int = 0
    """Total size of the recording [bytes]."""
    budget: dict[str, dict[str, float]] = field(default_factory=dict)
    """RMS of each per-signal error term over the received signals, all and by class
    (:func:`.gnss_sim.error_budget`)."""


def simulate(
    scene: Scene,
    out_dir: str | Path,
    epochs: int | None = None,
    seed: int = 0,
    sensors: bool = True,
) -> SimulationResult:
    """Simulate ``scene`` and write the recording into ``out_dir`` (see the package docstring for files)."""
    t0 = time.perf_counter()
    sim = Simulator(scene, epochs, seed)
    t1 = time.perf_counter()
    rec = sim.run_gnss()
    t2 = time.perf_counter()
    result = write_recording(sim, rec, Path(out_dir), sensors=sensors)
    t3 = time.perf_counter()
    timing = {"setup": t1 - t0, "gnss": t2 - t1, **result.timing_s, "total": t3 - t0}
    return SimulationResult(
        result.out_dir,
        result.files,
        result.epochs,
        result.stats,
        timing,
        result.size_bytes,
        error_budget(rec),
    )
