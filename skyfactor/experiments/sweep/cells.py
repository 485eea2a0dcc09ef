"""The cells of a sweep, their content-hash keys, and the work of one cell (run in a worker process).

Two kinds of cell:

- a **simulation cell** writes one recording (scene, seed, epochs, sensors) into
  ``DIR/recordings/<label>-<key>/``;
- an **estimation cell** runs one method with one settings point on one recording and writes its result
  folder (``metrics.json``, ``epochs.csv``, ``config.json``, ``table.md``; the plots with ``plots = true``)
  into ``DIR/cells/<recording>__<method>__p<point>-<key>/``.

A cell's key is the SHA-256 of what determines its result: for a simulation the scene file's content, seed,
epochs and sensors; for an estimation the key of its recording (a simulation's key, or the hashes of every
file a dataset reads: :func:`~skyfactor.experiments.results.outputs.dataset_inputs`), the method, the
settings point and the package version. A folder whose ``cell.json`` holds the key is finished, and a rerun
skips it. Folders appear whole: a cell writes into a hidden ``.partial-*`` folder beside its final one and
renames it into place last (:func:`_publish`), so an interrupted or killed cell leaves no folder that looks
finished. A cell that fails writes ``DIR/failed/<key>.json`` (its error) instead, and a rerun tries it again.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
import shutil
import time
import traceback
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ... import __version__
from .spec import DatasetRecording, SettingsPoint, SimulatedRecording, SweepSpec

__all__ = [
    "CELL_FILE",
    "EstimationCell",
    "SimulationCell",
    "cell_done",
    "estimation_cells",
    "execute_estimation",
    "execute_simulation",
    "file_sha256",
    "simulation_cells",
]

CELL_FILE = "cell.json"
"""The file that marks a cell's folder finished (holds the key and what the cell was)."""
_PARTIAL = ".partial-"


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _key(doc: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


@dataclass(frozen=True)
class SimulationCell:
    """One recording to simulate."""

    key: str
    """Content hash (module docstring)."""
    label: str
    """The recording's label."""
    scene: str
    """Built-in scene name or absolute scene file path."""
    seed: int
    """Random seed."""
    epochs: int | None
    """Epochs (None: the scene's)."""
    sensors: bool
    """Write the sensor bag."""
    folder: Path
    """Final folder of the recording."""

    @property
    def dataset(self) -> Path:
        """The recording's ``dataset.toml``."""
        return self.folder / "dataset.toml"


@dataclass(frozen=True)
class EstimationCell:
    """One method with one settings point on one recording."""

    key: str
    """Content hash (module docstring)."""
    recording: str
    """The recording's label."""
    method: str
    """Method name (``wls``, ``fg``, ...)."""
    point_index: int
    """Index of the settings point in the sweep's grid."""
    point: SettingsPoint
    """The settings point."""
    dataset: Path
    """The recording's ``dataset.toml`` (a simulation cell's, once it has run)."""
    needs: str | None
    """Key of the simulation cell that writes the recording (None for a recording on disk)."""
    plots: bool
    """Write the result folder's plots."""
    folder: Path
    """Final result folder."""


def _scene_hash(scene: str) -> str:
    if scene.endswith(".toml") or "/" in scene:
        return file_sha256(scene)
    from ..simulation import scene as scene_module

    text = resources.files(scene_module.__package__).joinpath("scenes", f"{scene}.toml").read_bytes()
    return hashlib.sha256(text).hexdigest()


def simulation_cells(spec: SweepSpec, out_dir: Path) -> list[SimulationCell]:
    """The simulation cells of ``spec`` (one per simulated recording), folders under ``out_dir``."""
    cells = []
    for rec in spec.recordings:
        if not isinstance(rec, SimulatedRecording):
            continue
        key = _key(
            {
                "kind": "simulation",
                "scene_sha256": _scene_hash(rec.scene),
                "seed": rec.seed,
                "epochs": rec.epochs,
                "sensors": rec.sensors,
                "skyfactor": __version__,
            }
        )
        folder = out_dir / "recordings" / f"{rec.label}-{key[:12]}"
        cells.append(SimulationCell(key, rec.label, rec.scene, rec.seed, rec.epochs, rec.sensors, folder))
    return cells


def _dataset_hash(dataset: Path) -> str:
    from ..datasets import load_dataset
    from ..results.outputs import dataset_inputs

    config = load_dataset(dataset)
    files = sorted({Path(os.path.realpath(p)) for p in dataset_inputs(config) if Path(p).is_file()})
    return _key({"files": [[p.name, file_sha256(p)] for p in files]})


def estimation_cells(spec: SweepSpec, out_dir: Path, sims: list[SimulationCell]) -> list[EstimationCell]:
    """The estimation cells of ``spec``: recordings x settings points x methods, in that order."""
    by_label = {s.label: s for s in sims}
    cells = []
    for rec in spec.recordings:
        if isinstance(rec, DatasetRecording):
            rec_key, dataset, needs = _dataset_hash(rec.dataset), rec.dataset, None
        else:
            sim = by_label[rec.label]
            rec_key, dataset, needs = sim.key, sim.dataset, sim.key
        for j, point in enumerate(spec.points):
            for m in spec.methods:
                key = _key(
                    {
                        "kind": "estimation",
                        "recording": rec_key,
                        "method": m.value,
                        "settings": point.as_dict(),
                        "plots": spec.plots,
                        "skyfactor": __version__,
                    }
                )
                folder = out_dir / "cells" / f"{rec.label}__{m.value}__p{j}-{key[:12]}"
                cells.append(
                    EstimationCell(key, rec.label, m.value, j, point, dataset, needs, spec.plots, folder)
                )
    return cells


def cell_done(folder: Path, key: str) -> bool:
    """Whether ``folder`` is a finished cell with this key."""
    try:
        doc = json.loads((folder / CELL_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and doc.get("key") == key


@contextlib.contextmanager
def _staging(folder: Path) -> Any:
    """A hidden folder beside ``folder`` to write the cell into; removed unless :func:`_publish` moved it."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    stage = folder.parent / f"{_PARTIAL}{folder.name}-{secrets.token_hex(4)}"
    stage.mkdir()
    try:
        yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _publish(stage: Path, folder: Path, cell_doc: dict[str, Any]) -> None:
    """Write ``cell.json`` into ``stage`` and rename it to ``folder`` (replacing an unfinished one)."""
    (stage / CELL_FILE).write_text(json.dumps(cell_doc, indent=2, default=str) + "\n", encoding="utf-8")
    if folder.exists():  # a leftover without cell.json, or one of another key: not a finished cell
        old = folder.parent / f"{_PARTIAL}old-{folder.name}-{secrets.token_hex(4)}"
        os.rename(folder, old)
        shutil.rmtree(old, ignore_errors=True)
    os.rename(stage, folder)


def _failure(out_dir: Path, key: str, what: str, exc: BaseException) -> dict[str, Any]:
    from ..cli.exits import one_line
    from ..results.outputs import atomic_write_text

    doc = {
        "key": key,
        "cell": what,
        "error": f"{type(exc).__name__}: {one_line(str(exc))}",
        "traceback": traceback.format_exception(exc),
    }
    atomic_write_text(out_dir / "failed" / f"{key}.json", json.dumps(doc, indent=2) + "\n")
    return {"key": key, "ok": False, "error": doc["error"], "seconds": 0.0, "cpu_s": 0.0}


def _clear_failure(out_dir: Path, key: str) -> None:
    with contextlib.suppress(OSError):
        (out_dir / "failed" / f"{key}.json").unlink()


def execute_simulation(cell: SimulationCell, out_dir: str) -> dict[str, Any]:
    """Simulate one recording into its folder; returns ``{"key", "ok", "error", "seconds", "cpu_s"}``.

    Any exception of the simulation is caught and recorded (``DIR/failed/<key>.json``); an interrupt is not.
    """
    from ..simulation import load_scene, simulate

    out = Path(out_dir)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        with _staging(cell.folder) as stage:
            simulate(load_scene(cell.scene), stage, epochs=cell.epochs, seed=cell.seed, sensors=cell.sensors)
            doc = {
                "key": cell.key,
                "kind": "simulation",
                "recording": cell.label,
                "scene": cell.scene,
                "seed": cell.seed,
                "epochs": cell.epochs,
                "sensors": cell.sensors,
                "skyfactor": __version__,
            }
            _publish(stage, cell.folder, doc)
    except Exception as exc:
        return _failure(out, cell.key, f"simulation {cell.label}", exc)
    _clear_failure(out, cell.key)
    return {"key": cell.key, "ok": True, "error": "", "seconds": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0}  # fmt: skip


def execute_estimation(cell: EstimationCell, out_dir: str) -> dict[str, Any]:
    """Run one estimation cell and write its result folder; returns as :func:`execute_simulation`."""
    from ..datasets import load_dataset
    from ..pipeline import parse_methods, run_dataset
    from ..results.folder import write_result_folder
    from .spec import build_settings

    out = Path(out_dir)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        config = load_dataset(cell.dataset)
        settings = build_settings(cell.point, parse_methods(cell.method), config.systems)
        result = run_dataset(config, settings)
        with _staging(cell.folder) as stage:
            write_result_folder(result, stage, plots=cell.plots)
            doc = {"key": cell.key, "kind": "estimation", "recording": cell.recording, "method": cell.method,
                   "point_index": cell.point_index, "settings": cell.point.as_dict(),
                   "dataset": str(cell.dataset), "skyfactor": __version__,
                   "seconds": time.perf_counter() - t0}  # fmt: skip
            _publish(stage, cell.folder, doc)
    except Exception as exc:
        return _failure(out, cell.key, f"{cell.recording} {cell.method} {cell.point.label}", exc)
    _clear_failure(out, cell.key)
    return {"key": cell.key, "ok": True, "error": "", "seconds": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0}  # fmt: skip
