"""The sweep file (``SWEEP.toml``): recordings x methods x settings grids, parsed and checked completely.

::

    [sweep]
    name = "canyons"                  # optional (default: the file's stem)
    methods = ["wls", "fg", "fg-huber"]
    baseline = "wls"                  # optional (default wls); one of the methods
    resamples = 2000                  # optional: bootstrap resamples of the paired comparisons
    seed = 0                          # optional: seed of the bootstrap
    plots = false                     # optional: also write each cell's result-folder plots

    [[recordings]]                    # simulated: a built-in scene or a scene .toml (relative to this file)
    scene = "canyon-regular"
    seeds = [1, 2]                    # one recording per seed
    epochs = 30                       # optional (default: the scene's)
    sensors = true                    # optional: camera, LiDAR and AHRS bag (false: GNSS and truth only)

    [[recordings]]                    # a recording on disk
    dataset = "$SKYFACTOR_DATA/hk/dataset.toml"
    name = "hk"                       # optional label (default: the dataset's name)

    [settings]                        # optional grids, each a non-empty list; the cells are their product
    uncorrected_nlos_sigma_m = [10.0, 30.0]
    "wls.elev_mask_deg" = [10.0, 15.0]

A setting is a field of :class:`~skyfactor.experiments.pipeline.PipelineSettings` (``fg_nc_kernel``), or of
its nested settings with a dotted name: ``wls.<field>`` (:class:`~skyfactor.estimation.wls.WlsSettings`;
``wls.weighting`` takes ``rtklib`` / ``cn0-elevation``), ``window.<field>``
(:class:`~skyfactor.estimation.window.WindowSettings`), ``nlos_noise.<field>``, and deeper
(``wls.integrity.gross_check``). A field in radians may be given in degrees as ``..._deg``. Enums take their
string values. Every point of the grid is built into real settings while the file is read, so an unknown
name, a wrong type or a value the settings refuse is an error naming the file, line and key before any
cell runs.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ...errors import ConfigError, InputFileError

if TYPE_CHECKING:
    from ...estimation.solution import Estimator
    from ..pipeline import PipelineSettings

__all__ = [
    "DatasetRecording",
    "SettingsPoint",
    "SimulatedRecording",
    "SweepSpec",
    "build_settings",
    "load_sweep",
    "setting_names",
]

_SWEEP_KEYS = {"name", "methods", "baseline", "resamples", "seed", "plots"}
_SCENE_KEYS = {"scene", "seeds", "epochs", "sensors", "name"}
_DATASET_KEYS = {"dataset", "name"}
_NOT_SWEEPABLE = {"methods", "progress", "sky_image_samples"}
"""PipelineSettings fields a sweep sets itself (``methods`` per cell; no progress bars inside cells)."""


@dataclass(frozen=True)
class SimulatedRecording:
    """One simulated recording of the sweep: a scene with one seed."""

    label: str
    """Name in tables and folder names (``canyon-regular-s1``)."""
    scene: str
    """Built-in scene name, or the absolute path of a scene ``.toml``."""
    seed: int
    """Random seed of the simulation."""
    epochs: int | None
    """1-Hz GNSS epochs (None: the scene's default)."""
    sensors: bool
    """Write the sensor bag (camera, LiDAR, AHRS)."""


@dataclass(frozen=True)
class DatasetRecording:
    """One recording on disk, given by its ``dataset.toml``."""

    label: str
    """Name in tables and folder names."""
    dataset: Path
    """The ``dataset.toml`` (absolute)."""


Recording = SimulatedRecording | DatasetRecording


@dataclass(frozen=True)
class SettingsPoint:
    """One point of the settings grid: setting name -> value, in the sweep file's order."""

    values: tuple[tuple[str, Any], ...]
    """``(dotted name, value)`` pairs (lists given as tuples)."""

    @property
    def label(self) -> str:
        """``name=value,...`` (``defaults`` for an empty point)."""
        if not self.values:
            return "defaults"
        return ",".join(f"{k}={_value_text(v)}" for k, v in self.values)

    def as_dict(self) -> dict[str, Any]:
        """Name -> value (JSON-ready)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in self.values}


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked sweep file."""

    source: Path
    """The sweep file."""
    name: str
    """Sweep name."""
    recordings: tuple[Recording, ...]
    """Recordings, in the file's order (one per seed of a scene)."""
    methods: tuple[Estimator, ...]
    """Methods, in report order."""
    baseline: Estimator
    """The method every other one is compared with."""
    points: tuple[SettingsPoint, ...]
    """The settings grid's points (one empty point without ``[settings]``)."""
    resamples: int = 2000
    """Bootstrap resamples of each paired comparison."""
    seed: int = 0
    """Seed of the bootstrap."""
    plots: bool = False
    """Write each cell's plots too."""

    @property
    def n_cells(self) -> int:
        """Estimation cells: recordings x methods x points."""
        return len(self.recordings) * len(self.methods) * len(self.points)


def _value_text(v: Any) -> str:
    if isinstance(v, tuple | list):
        return "[" + ",".join(_value_text(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


class _Doc:
    """The sweep file's text, for errors that name the line of a key."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.lines = text.splitlines()

    def line_of(self, key: str, after: int = 0) -> int | None:
        pat = re.compile(rf"^\s*(\"{re.escape(key)}\"|'{re.escape(key)}'|{re.escape(key)})\s*=")
        last = key.rsplit(".", 1)[-1]
        pat_last = re.compile(rf"^\s*{re.escape(last)}\s*=")
        for pattern in (pat, pat_last):
            for i, raw in enumerate(self.lines[after:], start=after + 1):
                if pattern.match(raw):
                    return i
        return None

    def table_line(self, header: str, nth: int = 0) -> int | None:
        seen = -1
        for i, raw in enumerate(self.lines, start=1):
            if raw.strip().replace(" ", "") == header:
                seen += 1
                if seen == nth:
                    return i
        return None

    def error(self, message: str, key: str | None = None, line: int | None = None) -> InputFileError:
        if line is None and key is not None:
            line = self.line_of(key)
        return InputFileError(self.path, message, line)


def _flatten(prefix: str, table: Mapping[str, Any]) -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for k, v in table.items():
        name = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out += _flatten(name, v)
        else:
            out.append((name, v))
    return out


def _base_objects() -> dict[str, Any]:
    """The default settings objects a dotted name starts from."""
    from ...estimation.window import WindowSettings
    from ...estimation.wls import WlsSettings
    from ..pipeline import PipelineSettings

    return {"": PipelineSettings(), "wls": WlsSettings(), "window": WindowSettings()}


def setting_names() -> list[str]:
    """Every name a ``[settings]`` grid may use (the ``_deg`` forms of radian fields included)."""
    objs = _base_objects()
    names: list[str] = []

    def walk(prefix: str, obj: Any) -> None:
        for f in dataclasses.fields(obj):
            name = f"{prefix}{f.name}"
            if not prefix and f.name in _NOT_SWEEPABLE:
                continue
            value = getattr(obj, f.name)
            if not prefix and f.name in ("wls", "window"):
                walk(f"{f.name}.", objs[f.name])
                continue
            if dataclasses.is_dataclass(value) and not isinstance(value, type) and f.name != "weighting":
                walk(f"{name}.", value)
                continue
            names.append(name)
            if f.name.endswith("_rad"):
                names.append(name[: -len("_rad")] + "_deg")

    walk("", objs[""])
    return sorted(names)


def _convert(name: str, default: Any, value: Any) -> Any:
    """``value`` for a field whose default is ``default``, converted (enums, tuples); ConfigError if wrong."""
    if name.rsplit(".", 1)[-1] == "weighting":
        from ...gnss.weighting import weighting_from_name

        if not isinstance(value, str):
            raise ConfigError(f"must be a weighting model's name (rtklib, cn0-elevation), got {value!r}")
        return weighting_from_name(value)
    if isinstance(default, Enum):
        try:
            return type(default)(value)
        except ValueError:
            choices = ", ".join(str(m.value) for m in type(default))
            raise ConfigError(f"must be one of {choices}, got {value!r}") from None
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"must be true or false, got {value!r}")
        return value
    if isinstance(default, int | float) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"must be a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"must be finite, got {value!r}")
        if isinstance(default, int) and not isinstance(value, int):
            raise ConfigError(f"must be an integer, got {value!r}")
        return float(value) if isinstance(default, float) else value
    if isinstance(default, tuple):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"must be a list, got {value!r}")
        return tuple(value)
    if isinstance(default, str) and not isinstance(value, str):
        raise ConfigError(f"must be a string, got {value!r}")
    return value


def _set_path(obj: Any, parts: Sequence[str], value: Any, full: str) -> Any:
    """``obj`` with the field at ``parts`` replaced by ``value`` (nested dataclasses rebuilt)."""
    head = parts[0]
    names = {f.name for f in dataclasses.fields(obj)}
    if len(parts) == 1:
        if head not in names and head.endswith("_deg") and head[: -len("_deg")] + "_rad" in names:
            rad = head[: -len("_deg")] + "_rad"
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"must be a number of degrees, got {value!r}")
            return dataclasses.replace(obj, **{rad: math.radians(float(value))})
        if head not in names:
            raise ConfigError("unknown setting")
        return dataclasses.replace(obj, **{head: _convert(full, getattr(obj, head), value)})
    if head not in names:
        raise ConfigError("unknown setting")
    inner = getattr(obj, head)
    if not (dataclasses.is_dataclass(inner) and not isinstance(inner, type)):
        raise ConfigError(f"{head} has no fields to set")
    return dataclasses.replace(obj, **{head: _set_path(inner, parts[1:], value, full)})


def build_settings(
    point: SettingsPoint,
    methods: Sequence[Estimator],
    systems: Sequence[str],
    *,
    progress: bool = False,
) -> PipelineSettings:
    """The :class:`PipelineSettings` of one cell: the point's values over the defaults the pipeline uses for
    a dataset with ``systems`` (``wls``: RTKLIB's defaults with those systems; ``window``: the pipeline's
    window defaults). Raises ConfigError ``NAME: what is wrong``."""
    from ...estimation.wls import WlsSettings
    from ..pipeline import PipelineSettings, window_settings

    top: dict[str, Any] = {}
    wls_items: list[tuple[list[str], Any, str]] = []
    window_items: list[tuple[list[str], Any, str]] = []
    base = PipelineSettings(methods=tuple(methods), progress=progress)
    for name, value in point.values:
        parts = name.split(".")
        if parts[0] == "wls" and len(parts) > 1:
            wls_items.append((parts[1:], value, name))
        elif parts[0] == "window" and len(parts) > 1:
            window_items.append((parts[1:], value, name))
        elif parts[0] in _NOT_SWEEPABLE or parts[0] in ("wls", "window"):
            raise ConfigError(f"{name}: not a setting a sweep can vary (give wls.<field> / window.<field>)")
        else:
            top[name] = value
    settings = base
    for name, value in top.items():
        try:
            settings = _set_path(settings, name.split("."), value, name)
        except ConfigError as exc:
            raise ConfigError(f"{name}: {exc}") from None
    ws: Any = WlsSettings(systems=tuple(systems))
    for parts, value, name in wls_items:
        try:
            ws = _set_path(ws, parts, value, name)
        except ConfigError as exc:
            raise ConfigError(f"{name}: {exc}") from None
    settings = dataclasses.replace(settings, wls=ws if wls_items else None)
    if window_items:
        win: Any = window_settings(settings, ws)
        for parts, value, name in window_items:
            try:
                win = _set_path(win, parts, value, name)
            except ConfigError as exc:
                raise ConfigError(f"{name}: {exc}") from None
        settings = dataclasses.replace(settings, window=win)
    return settings


def _suggest(name: str) -> str:
    close = difflib.get_close_matches(name, setting_names(), n=3, cutoff=0.6)
    return (
        f"; did you mean {', '.join(close)}?"
        if close
        else "; skyfactor.experiments.sweep.setting_names() lists them"
    )


def _int_list(doc: _Doc, key: str, v: Any, lo: int, hi: int, line: int | None) -> tuple[int, ...]:
    items = v if isinstance(v, list) else [v]
    if not items:
        raise doc.error(f"[[recordings]] {key}: empty list; give at least one", line=line)
    for x in items:
        if isinstance(x, bool) or not isinstance(x, int) or not lo <= x <= hi:
            raise doc.error(f"[[recordings]] {key}: expected integers in [{lo}, {hi}], got {x!r}", line=line)
    return tuple(items)


def _parse_recordings(doc: _Doc, base: Path, raw: Any) -> tuple[Recording, ...]:
    from ..cli.args import MAX_EPOCHS, MAX_SEED
    from ..datasets import load_dataset
    from ..datasets.data_root import expand_data_path
    from ..simulation import builtin_scene_names, load_scene

    if not isinstance(raw, list) or not raw:
        raise doc.error(
            'no [[recordings]]; add at least one (scene = "canyon-regular", seeds = [1] or dataset = "...")'
        )
    out: list[Recording] = []
    for i, rec in enumerate(raw):
        line = doc.table_line("[[recordings]]", i)
        if not isinstance(rec, dict):
            raise doc.error("[[recordings]] must be tables", line=line)
        has_scene, has_dataset = "scene" in rec, "dataset" in rec
        if has_scene == has_dataset:
            raise doc.error("[[recordings]]: give exactly one of scene = ... or dataset = ...", line=line)
        keys = _SCENE_KEYS if has_scene else _DATASET_KEYS
        unknown = sorted(set(rec) - keys)
        if unknown:
            raise doc.error(
                f"[[recordings]] {unknown[0]}: unknown key (known: {', '.join(sorted(keys))})",
                line=doc.line_of(unknown[0], line or 0),
            )
        label = rec.get("name")
        if label is not None and (not isinstance(label, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", label)):
            raise doc.error(
                f"[[recordings]] name: letters, digits, '_', '.', '-' only, got {label!r}",
                line=doc.line_of("name", line or 0),
            )
        if has_dataset:
            text = rec["dataset"]
            if not isinstance(text, str) or not text.strip():
                raise doc.error(
                    "[[recordings]] dataset: must be a path", line=doc.line_of("dataset", line or 0)
                )
            path = Path(expand_data_path(text) or text)
            path = path if path.is_absolute() else (base / path)
            if not path.is_file():
                raise doc.error(
                    f"[[recordings]] dataset: {path}: no such file; check the path",
                    line=doc.line_of("dataset", line or 0),
                )
            config = load_dataset(path)  # a malformed dataset file is an error now, not in a cell
            out.append(DatasetRecording(label or config.name, path.resolve()))
            continue
        scene = rec["scene"]
        sline = doc.line_of("scene", line or 0)
        if not isinstance(scene, str) or not scene.strip():
            raise doc.error("[[recordings]] scene: must be a built-in scene name or a .toml path", line=sline)
        if scene.endswith(".toml") or "/" in scene:
            sp = Path(scene) if Path(scene).is_absolute() else base / scene
            if not sp.is_file():
                raise doc.error(f"[[recordings]] scene: {sp}: no such file; check the path", line=sline)
            scene_ref = str(sp.resolve())
        else:
            if scene not in builtin_scene_names():
                raise doc.error(
                    f"[[recordings]] scene: no built-in scene {scene!r}; choose from "
                    f"{', '.join(builtin_scene_names())} or give a scene .toml",
                    line=sline,
                )
            scene_ref = scene
        try:
            loaded = load_scene(scene_ref)
        except ConfigError as exc:
            raise doc.error(f"[[recordings]] scene: {exc}", line=sline) from None
        if "seeds" not in rec:
            raise doc.error("[[recordings]] seeds: missing; e.g. seeds = [1, 2]", line=line)
        seeds = _int_list(doc, "seeds", rec["seeds"], 0, MAX_SEED, doc.line_of("seeds", line or 0))
        epochs = rec.get("epochs")
        if epochs is not None:
            epochs = _int_list(doc, "epochs", epochs, 1, MAX_EPOCHS, doc.line_of("epochs", line or 0))
            if len(epochs) != 1:
                raise doc.error("[[recordings]] epochs: one number", line=doc.line_of("epochs", line or 0))
            epochs = epochs[0]
        sensors = rec.get("sensors", True)
        if not isinstance(sensors, bool):
            raise doc.error(
                f"[[recordings]] sensors: must be true or false, got {sensors!r}",
                line=doc.line_of("sensors", line or 0),
            )
        name = label or loaded.name
        for s in seeds:
            out.append(SimulatedRecording(f"{name}-s{s}", scene_ref, int(s), epochs, sensors))
    labels = [r.label for r in out]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise doc.error(f"[[recordings]]: the recording {dup[0]!r} is listed twice; give it a distinct name")
    return tuple(out)


def _parse_points(
    doc: _Doc, raw: Any, methods: Sequence[Estimator], systems: Sequence[str]
) -> tuple[SettingsPoint, ...]:
    if raw is None:
        return (SettingsPoint(()),)
    if not isinstance(raw, dict):
        raise doc.error("[settings] must be a table of lists", key="settings")
    grids: list[tuple[str, list[Any]]] = []
    for name, values in _flatten("", raw):
        line = doc.line_of(name)
        if not isinstance(values, list):
            raise doc.error(f"[settings] {name}: must be a list of values, e.g. [{values!r}]", line=line)
        if not values:
            raise doc.error(f"[settings] {name}: empty grid; give at least one value", line=line)
        for v in values:
            try:
                build_settings(SettingsPoint(((name, v),)), methods, systems)
            except ConfigError as exc:
                msg = str(exc)
                if msg.endswith("unknown setting"):
                    raise doc.error(
                        f"[settings] {name}: unknown setting{_suggest(name)}", line=line
                    ) from None
                raise doc.error(f"[settings] {msg}", line=line) from None
        grids.append((name, [tuple(v) if isinstance(v, list) else v for v in values]))
    points = tuple(
        SettingsPoint(tuple(zip([g[0] for g in grids], combo, strict=True)))
        for combo in itertools.product(*(g[1] for g in grids))
    )
    for p in points:  # the combinations too (one value may be checked against another)
        try:
            build_settings(p, methods, systems)
        except ConfigError as exc:
            raise doc.error(f"[settings] {p.label}: {exc}", key="settings") from None
    return points


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file (module docstring); raises :class:`InputFileError` naming the file, line
    and key for anything wrong: nothing has run when it returns."""
    from ..pipeline import parse_methods
    from ..pipeline.settings import Estimator

    p = Path(path)
    if not p.is_file():
        raise InputFileError(p, "no such file (the sweep file); check the path")
    try:
        text = p.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except OSError as exc:
        raise InputFileError(p, f"cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise InputFileError(p, f"not valid TOML ({exc})", int(m.group(1)) if m else None) from None
    doc = _Doc(p, text)
    unknown = sorted(set(data) - {"sweep", "recordings", "settings"})
    if unknown:
        raise doc.error(
            f"unknown table [{unknown[0]}] (known: [sweep], [[recordings]], [settings])",
            line=doc.table_line(f"[{unknown[0]}]") or doc.table_line(f"[[{unknown[0]}]]"),
        )
    head = data.get("sweep")
    if not isinstance(head, dict):
        raise doc.error('no [sweep] table; add one with methods = ["wls", ...]')
    bad = sorted(set(head) - _SWEEP_KEYS)
    if bad:
        raise doc.error(
            f"[sweep] {bad[0]}: unknown key (known: {', '.join(sorted(_SWEEP_KEYS))})", key=bad[0]
        )
    raw_methods = head.get("methods")
    if not isinstance(raw_methods, list) or not all(isinstance(m, str) for m in raw_methods):
        raise doc.error('[sweep] methods: missing or not a list of names, e.g. ["wls", "fg"]', key="methods")
    if not raw_methods:
        raise doc.error("[sweep] methods: empty list; give at least one method", key="methods")
    try:
        methods = parse_methods(raw_methods)
    except ConfigError as exc:
        raise doc.error(f"[sweep] methods: {exc}", key="methods") from None
    baseline_text = head.get("baseline", "wls")
    if baseline_text not in [m.value for m in methods]:
        raise doc.error(
            f"[sweep] baseline: {baseline_text!r} is not among the methods ({', '.join(m.value for m in methods)});"
            " add it to methods or choose another baseline",
            key="baseline" if "baseline" in head else "methods",
        )
    name = head.get("name", p.stem)
    if not isinstance(name, str) or not name.strip():
        raise doc.error("[sweep] name: must be a non-empty string", key="name")
    resamples = head.get("resamples", 2000)
    if isinstance(resamples, bool) or not isinstance(resamples, int) or not 100 <= resamples <= 1_000_000:
        raise doc.error(
            f"[sweep] resamples: an integer in [100, 1000000], got {resamples!r}", key="resamples"
        )
    seed = head.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise doc.error(f"[sweep] seed: an integer in [0, 2^32 - 1], got {seed!r}", key="seed")
    plots = head.get("plots", False)
    if not isinstance(plots, bool):
        raise doc.error(f"[sweep] plots: true or false, got {plots!r}", key="plots")
    recordings = _parse_recordings(doc, p.resolve().parent, data.get("recordings"))
    points = _parse_points(doc, data.get("settings"), methods, ("G", "C", "E"))
    return SweepSpec(
        source=p.resolve(),
        name=name,
        recordings=recordings,
        methods=methods,
        baseline=Estimator(baseline_text),
        points=points,
        resamples=resamples,
        seed=seed,
        plots=plots,
    )
