"""The demo: the main job on the built-in default, as a typed API under ``skyfactor demo``.

Simulates both built-in canyons with fixed seeds (:data:`SCENES`), runs every method (the default ones and
``window``, the sliding window with the camera, LiDAR and AHRS heading) on each recording, writes one
result folder per canyon, and tabulates the mean 2D errors with the paper's figures (Bai, Wen, Hsu 2020,
Tables 2-4, 7, 8; :data:`PAPER`) beside ours (:func:`demo_table`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .pipeline import Estimator

__all__ = ["PAPER", "SCENES", "DemoCanyon", "DemoResult", "demo_methods", "demo_table", "run_demo"]

SCENES: dict[str, int] = {"canyon-regular": 2020, "canyon-irregular": 2021}
"""Built-in scenes of the demo and their fixed seeds."""

PAPER: dict[str, dict[str, float]] = {
    "canyon-regular": {"wls": 27.18, "wls-nc": 18.49, "wls-ne_availability": 0.097, "nlos_fraction": 0.7365},
    "canyon-irregular": {
        "wls": 17.51,
        "wls-nc": 12.07,
        "wls-ne_availability": 0.359,
        "nlos_fraction": 0.5960,
    },
}
"""The paper's mean 2D errors [m], WLS-NE availability and NLOS fraction per canyon."""


def demo_methods() -> tuple[Estimator, ...]:
    """Methods of the demo: the pipeline's defaults, ``window`` (about 1 s per canyon at 150 epochs) and
    ``ins`` (the GNSS/INS window on the recording's 100 Hz IMU, a few seconds per canyon)."""
    from .pipeline import DEFAULT_METHODS, Estimator

    return (*DEFAULT_METHODS, Estimator.WINDOW, Estimator.INS)


@dataclass(frozen=True)
class DemoCanyon:
    """One canyon of the demo: where its recording and result folder are, and the metrics read back."""

    name: str
    """Built-in scene name."""
    seed: int
    """Random seed of the simulation."""
    recording: Path
    """The simulated recording folder (with its ``dataset.toml``)."""
    results: Path
    """The result folder written for it."""
    metrics: dict[str, Any]
    """Its ``metrics.json``, read back from the folder."""


@dataclass(frozen=True)
class DemoResult:
    """What :func:`run_demo` produced."""

    out: Path
    """The output folder (one sub-folder per canyon)."""
    canyons: tuple[DemoCanyon, ...]
    """The canyons in the order of :data:`SCENES`."""
    total_s: float
    """Wall time of the whole demo [s]."""


def run_demo(
    out_dir: str | Path,
    *,
    epochs: int = 150,
    methods: Sequence[Estimator] | None = None,
    visibility: str = "default",
    progress: bool = True,
    on_stage: Callable[[str], None] | None = None,
) -> DemoResult:
    """Simulate each canyon of :data:`SCENES` into ``OUT/<name>/recording``, run ``methods`` (default
    :func:`demo_methods`) and write ``OUT/<name>/results``.

    Every file is written atomically (recordings and result folders: see
    :func:`skyfactor.experiments.results.outputs.staged_folder`). ``on_stage`` is called with a one-line
    description before each simulation and run. Raises
    :class:`~skyfactor.experiments.results.outputs.OutputPathError` before anything is computed when an
    output folder is taken by a file.
    """
    from ..perception.classes import VisibilityMethod
    from .datasets import load_dataset
    from .pipeline import PipelineSettings, run_dataset
    from .results.folder import read_result_folder, write_result_folder
    from .results.outputs import check_output_folder, staged_folder
    from .simulation.scene import load_scene
    from .simulation.simulate import simulate

    out = check_output_folder(out_dir, "--out")
    for name in SCENES:
        for sub in (out / name, out / name / "recording", out / name / "results"):
            if sub.exists() and not sub.is_dir():
                check_output_folder(sub, "--out")  # says which file is in the way
    chosen = demo_methods() if methods is None else tuple(methods)
    t_start = time.perf_counter()
    canyons = []
    for name, seed in SCENES.items():
        rec_dir, res_dir = out / name / "recording", out / name / "results"
        if on_stage is not None:
            on_stage(f"simulating {name} ({epochs} epochs, seed {seed}) ...")
        with staged_folder(rec_dir) as stage:
            simulate(load_scene(name), stage, epochs=epochs, seed=seed)
        config = load_dataset(rec_dir / "dataset.toml")
        settings = PipelineSettings(
            methods=chosen, visibility_method=VisibilityMethod(visibility), progress=progress
        )
        if on_stage is not None:
            on_stage(f"running {', '.join(str(m) for m in chosen)} on {name} ...")
        result = run_dataset(config, settings)
        write_result_folder(result, res_dir)
        metrics = read_result_folder(res_dir).metrics
        canyons.append(DemoCanyon(name, seed, rec_dir, res_dir, metrics))
    return DemoResult(out, tuple(canyons), time.perf_counter() - t_start)


def _f(v: Any, fmt: str = "{:.2f}") -> str:
    return "-" if v is None else fmt.format(v)


def demo_table(result: DemoResult) -> str:
    """The demo's markdown table: mean 2D error per method and canyon, the paper's figures in brackets."""
    lines = ["", "skyfactor demo: mean 2D error [m] (paper's figure in brackets)", ""]
    lines.append(
        "| canyon | wls | wls-ne | wls-nc | fg | fg-nc | fg-huber | window | ins | wls-ne avail. | NLOS fraction |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for canyon in result.canyons:
        m = canyon.metrics
        meth = m.get("methods", {})
        paper = PAPER[canyon.name]

        def mean(method: str, meth: dict[str, Any] = meth) -> Any:
            return meth.get(method, {}).get("mean_2d_m")

        lines.append(
            f"| {canyon.name} | {_f(mean('wls'))} [{paper['wls']:.2f}] | {_f(mean('wls-ne'))} | "
            f"{_f(mean('wls-nc'))} [{paper['wls-nc']:.2f}] | {_f(mean('fg'))} | {_f(mean('fg-nc'))} | "
            f"{_f(mean('fg-huber'))} | {_f(mean('window'))} | {_f(mean('ins'))} | "
            f"{_f(meth.get('wls-ne', {}).get('availability'), '{:.1%}')} "
            f"[{paper['wls-ne_availability']:.1%}] | "
            f"{_f(m.get('satellites', {}).get('nlos_fraction'), '{:.1%}')} [{paper['nlos_fraction']:.1%}] |"
        )
        vis = m.get("visibility")
        if vis:
            lines.append(
                f"|   visibility accuracy | LOS {_f(vis.get('los_accuracy'), '{:.1%}')} [paper 93.0-96.3%], "
                f"NLOS {_f(vis.get('nlos_accuracy'), '{:.1%}')} [paper 89.6-95.2%] |||||||||"
            )
    lines += ["", f"result folders under {result.out}/ (table.md, metrics.json, epochs.csv, plots); "
              f"total {result.total_s:.0f} s"]  # fmt: skip
    return "\n".join(lines)
