"""The sweep folder's manifest and report: ``sweep.json``, ``summary.csv``, ``report.md``, ``figures/``.

Built from the cell folders alone (the manifest says which cell is which), so ``skyfactor report DIR``
rebuilds it at any time, and the report is the same whichever engine ran the cells.

- ``summary.csv``: one row per recording x settings point x method: its status, every numeric entry of the
  method in the cell's ``metrics.json`` (read generically: new metrics columns appear as they are added;
  the timing is left out), and the paired comparison with the baseline on the same recording and point
  (:mod:`.bootstrap`: epochs, block length, mean and RMS 2D error differences with 95 % intervals, outcome).
  Floats are written at full precision (``repr``).
- ``report.md``: the tables per settings point, the win / tie / loss counts of each method against the
  baseline across recordings, the failed cells.
- ``figures/cdf_<recording>_p<point>.png``: the 2D error CDF of every method.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ...errors import InputFileError
from .bootstrap import PairedComparison, paired_comparison

if TYPE_CHECKING:
    from .cells import EstimationCell, SimulationCell
    from .spec import SweepSpec

__all__ = [
    "COMPARISON_COLUMNS",
    "MANIFEST",
    "SweepReport",
    "is_sweep_folder",
    "load_manifest",
    "sweep_report",
    "write_manifest",
    "write_sweep_report",
]

MANIFEST = "sweep.json"
"""The sweep folder's manifest: the sweep's settings and every cell's key and folder."""
COMPARISON_COLUMNS = (
    "n_paired",
    "block_length_epochs",
    "d_mean_2d_m",
    "d_mean_lo_m",
    "d_mean_hi_m",
    "d_rms_2d_m",
    "d_rms_lo_m",
    "d_rms_hi_m",
    "outcome",
)
"""The paired-comparison columns of ``summary.csv`` (empty for the baseline itself)."""
_MIN_PAIRED = 4
_FIRST_METRICS = ("mean_2d_m", "std_2d_m", "max_2d_m", "rms_2d_m", "p95_2d_m", "mean_3d_m", "availability",
                  "epochs_solved")  # fmt: skip


def is_sweep_folder(path: str | Path) -> bool:
    """Whether ``path`` holds a sweep manifest."""
    return (Path(path) / MANIFEST).is_file()


def write_manifest(
    spec: SweepSpec, out_dir: Path, sims: list[SimulationCell], ests: list[EstimationCell]
) -> None:
    """Write ``DIR/sweep.json`` (atomically)."""
    from ... import __version__
    from ..results.outputs import atomic_write_text

    doc = {
        "skyfactor": __version__,
        "sweep": spec.name,
        "source": str(spec.source),
        "baseline": spec.baseline.value,
        "methods": [m.value for m in spec.methods],
        "recordings": [r.label for r in spec.recordings],
        "points": [
            {"index": j, "label": p.label, "settings": p.as_dict()} for j, p in enumerate(spec.points)
        ],
        "resamples": spec.resamples,
        "seed": spec.seed,
        "simulations": [
            {"key": s.key, "recording": s.label, "folder": s.folder.relative_to(out_dir).as_posix()}
            for s in sims
        ],
        "cells": [
            {
                "key": e.key,
                "recording": e.recording,
                "method": e.method,
                "point": e.point_index,
                "folder": e.folder.relative_to(out_dir).as_posix(),
            }
            for e in ests
        ],
    }
    atomic_write_text(out_dir / MANIFEST, json.dumps(doc, indent=2) + "\n")


def load_manifest(path: str | Path) -> dict[str, Any]:
    """Read ``DIR/sweep.json``; InputFileError when missing or malformed."""
    f = Path(path) / MANIFEST
    if not f.is_file():
        raise InputFileError(f, "no sweep.json: not a sweep folder of 'skyfactor sweep'")
    try:
        doc = json.loads(f.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputFileError(f, f"not valid JSON ({exc.msg})", line=exc.lineno) from None
    for key in ("cells", "methods", "recordings", "points", "baseline"):
        if not isinstance(doc, dict) or key not in doc:
            raise InputFileError(f, f"no {key!r} entry; was it written by 'skyfactor sweep'?")
    return dict(doc)


def _epoch_errors(folder: Path, method: str) -> dict[tuple[int, float], float]:
    """(week, tow) -> 2D error of the epochs with truth that ``method`` solved, from ``epochs.csv``."""
    out: dict[tuple[int, float], float] = {}
    with (folder / "epochs.csv").open(encoding="utf-8", newline="") as fh:
        for row in csv.DictReader(fh):
            if row.get("method") != method or row.get("has_truth") != "1" or not row.get("err_2d_m"):
                continue
            try:
                out[(int(row["week"]), float(row["tow"]))] = float(row["err_2d_m"])
            except (KeyError, ValueError):
                continue
    return out


def _numeric(entry: dict[str, Any]) -> dict[str, float | int]:
    return {k: v for k, v in entry.items() if isinstance(v, int | float) and not isinstance(v, bool)}


def _seed(base: int, *parts: str) -> int:
    h = hashlib.sha256(json.dumps([base, *parts]).encode()).digest()
    return int.from_bytes(h[:4], "little")


@dataclass(frozen=True)
class _Row:
    recording: str
    point: int
    method: str
    status: str
    error: str
    metrics: dict[str, float | int]
    errors_2d: dict[tuple[int, float], float]
    comparison: PairedComparison | None


@dataclass(frozen=True)
class SweepReport:
    """The report of a sweep folder, built by :func:`sweep_report`."""

    summary_csv: str
    """``summary.csv``."""
    report_md: str
    """``report.md``."""
    rows: tuple[_Row, ...]
    """One per recording x point x method."""
    manifest: dict[str, Any]
    """The sweep's manifest."""

    def wins(self) -> dict[tuple[int, str], tuple[int, int, int]]:
        """(point, method) -> (wins, ties, losses) against the baseline across recordings."""
        out: dict[tuple[int, str], list[int]] = {}
        for r in self.rows:
            if r.comparison is None:
                continue
            c = out.setdefault((r.point, r.method), [0, 0, 0])
            c[("win", "tie", "loss").index(r.comparison.outcome)] += 1
        return {k: (v[0], v[1], v[2]) for k, v in out.items()}


def _read_rows(out: Path, man: dict[str, Any]) -> list[_Row]:
    failed: dict[str, str] = {}
    for f in sorted((out / "failed").glob("*.json")) if (out / "failed").is_dir() else []:
        try:
            failed[f.stem] = str(json.loads(f.read_text(encoding="utf-8")).get("error", "failed"))
        except (OSError, ValueError):
            failed[f.stem] = "failed (unreadable failure record)"
    sim_of = {s["recording"]: s["key"] for s in man.get("simulations", [])}
    rows: list[_Row] = []
    from .cells import cell_done

    for c in man["cells"]:
        folder = out / c["folder"]
        method = str(c["method"])
        if not cell_done(folder, c["key"]):
            err = failed.get(c["key"]) or failed.get(sim_of.get(c["recording"], ""), "")
            if err and c["key"] not in failed:
                err = f"its recording failed to simulate: {err}"
            rows.append(_Row(c["recording"], int(c["point"]), method, "failed" if err else "missing", err, {},
                             {}, None))  # fmt: skip
            continue
        metrics = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
        entry = metrics.get("methods", {}).get(method, {})
        status = str(entry.get("status", "ok"))
        rows.append(_Row(c["recording"], int(c["point"]), method, status, str(entry.get("reason", "")),
                         _numeric(entry), _epoch_errors(folder, method), None))  # fmt: skip
    return rows


def _compare(rows: list[_Row], man: dict[str, Any]) -> list[_Row]:
    base = str(man["baseline"])
    by = {(r.recording, r.point, r.method): r for r in rows}
    out = []
    for r in rows:
        b = by.get((r.recording, r.point, base))
        comp = None
        if r.method != base and b is not None and r.errors_2d and b.errors_2d:
            common = sorted(set(r.errors_2d) & set(b.errors_2d))
            if len(common) >= _MIN_PAIRED:
                comp = paired_comparison(
                    [r.errors_2d[k] for k in common],
                    [b.errors_2d[k] for k in common],
                    resamples=int(man.get("resamples", 2000)),
                    seed=_seed(int(man.get("seed", 0)), r.recording, str(r.point), r.method),
                )
        out.append(_Row(r.recording, r.point, r.method, r.status, r.error, r.metrics, r.errors_2d, comp))
    return out


def _f(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def _summary_csv(rows: list[_Row], man: dict[str, Any]) -> str:
    keys = {k for r in rows for k in r.metrics}
    metric_cols = [k for k in _FIRST_METRICS if k in keys] + sorted(keys - set(_FIRST_METRICS))
    labels = {int(p["index"]): str(p["label"]) for p in man["points"]}
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        ["recording", "point", "settings", "method", "status", "error", *metric_cols, *COMPARISON_COLUMNS]
    )
    for r in rows:
        c = r.comparison
        comp = (
            [c.n_epochs, c.block_length, c.d_mean_2d_m, c.d_mean_lo_m, c.d_mean_hi_m, c.d_rms_2d_m, c.d_rms_lo_m,
             c.d_rms_hi_m, c.outcome]
            if c is not None
            else [""] * len(COMPARISON_COLUMNS)
        )  # fmt: skip
        w.writerow([r.recording, r.point, labels.get(r.point, ""), r.method, r.status, r.error,
                    *[_f(r.metrics.get(k)) for k in metric_cols], *[_f(v) for v in comp]])  # fmt: skip
    return buf.getvalue()


def _n(v: Any, fmt: str = "{:.2f}") -> str:
    return "-" if v is None else fmt.format(v)


def _report_md(rep_rows: list[_Row], man: dict[str, Any], figures: list[str]) -> str:
    base = str(man["baseline"])
    rs = int(man.get("resamples", 2000))
    cov_keys = sorted({k for r in rep_rows for k in r.metrics if "coverage" in k})
    n_failed = sum(r.status == "failed" for r in rep_rows)
    n_missing = sum(r.status == "missing" for r in rep_rows)
    lines = [f"# Sweep {man.get('sweep', '')}", ""]
    lines.append(
        f"{len(man['recordings'])} recordings x {len(man['methods'])} methods x {len(man['points'])} settings "
        f"points = {len(rep_rows)} cells; {n_failed} failed, {n_missing} not run."
    )
    lines += [
        "",
        f"Paired comparisons against the baseline `{base}` on the epochs both solved with truth: "
        f"difference of the mean and of the RMS 2D error (method - {base}; negative = better) with a 95 % "
        f"interval from a moving-block bootstrap over epochs ({rs} resamples, studentized, variance "
        "extrapolated in the block length; block length L chosen per comparison by the Politis-White rule, "
        "column L, in epochs). win / loss: the mean difference's interval lies below / above 0; else tie.",
    ]
    for p in man["points"]:
        j = int(p["index"])
        lines += ["", f"## Settings: {p['label']}", ""]
        head = ["recording", "method", "mean 2D (m)", "RMS 2D (m)", "95% 2D (m)", "availability"]
        head += [k for k in cov_keys] + [
            f"d mean vs {base} (m) [95% CI]",
            "d RMS (m) [95% CI]",
            "L",
            "outcome",
        ]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "|".join("---" for _ in head) + "|")
        for r in (r for r in rep_rows if r.point == j):
            m = r.metrics
            if r.status not in ("ok",):
                cells = [r.recording, r.method, f"{r.status}: {r.error}".rstrip(": ")] + [""] * (
                    len(head) - 3
                )
                lines.append("| " + " | ".join(cells) + " |")
                continue
            c = r.comparison
            comp = (
                [f"{c.d_mean_2d_m:+.2f} [{c.d_mean_lo_m:+.2f}, {c.d_mean_hi_m:+.2f}]",
                 f"{c.d_rms_2d_m:+.2f} [{c.d_rms_lo_m:+.2f}, {c.d_rms_hi_m:+.2f}]", str(c.block_length), c.outcome]
                if c is not None
                else ["baseline" if r.method == base else f"- (< {_MIN_PAIRED} epochs paired with {base})", "", "", ""]
            )  # fmt: skip
            stats = [_n(m.get(k)) for k in ("mean_2d_m", "rms_2d_m", "p95_2d_m")]
            stats += [_n(m.get(k), "{:.1%}") for k in ("availability", *cov_keys)]
            cells = [r.recording, r.method, *stats, *comp]
            lines.append("| " + " | ".join(cells) + " |")
    rep = SweepReport("", "", tuple(rep_rows), man)
    wins = rep.wins()
    lines += ["", f"## Win / tie / loss against {base} across recordings", ""]
    lines += ["| settings | method | wins | ties | losses |", "|---|---|---|---|---|"]
    for p in man["points"]:
        for method in man["methods"]:
            if method == base:
                continue
            wtl = wins.get((int(p["index"]), method))
            if wtl is not None:
                lines.append(f"| {p['label']} | {method} | {wtl[0]} | {wtl[1]} | {wtl[2]} |")
    bad = [r for r in rep_rows if r.status in ("failed", "missing")]
    if bad:
        lines += ["", "## Cells without a result", ""]
        lines += [
            f"- {r.recording} / {r.method} / point {r.point}: {r.status} {r.error}".rstrip() for r in bad
        ]
    if figures:
        lines += ["", "## Error CDFs", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"


def _cdf_figures(rows: list[_Row], man: dict[str, Any], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..results.outputs import atomic_write_bytes

    names: list[str] = []
    for rec in man["recordings"]:
        for p in man["points"]:
            j = int(p["index"])
            series = [(r.method, np.sort(np.fromiter(r.errors_2d.values(), float)))
                      for r in rows if r.recording == rec and r.point == j and r.errors_2d]  # fmt: skip
            if not series:
                continue
            fig, ax = plt.subplots(figsize=(6.0, 4.0), dpi=100)
            for method, e in series:
                ax.step(e, np.arange(1, e.size + 1) / e.size, where="post", label=f"{method} (n={e.size})")
            ax.set_xlabel("2D error (m)")
            ax.set_ylabel("fraction of epochs")
            ax.set_title(f"{rec}, {p['label']}", fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
            buf = io.BytesIO()
            fig.savefig(buf, format="png")
            plt.close(fig)
            name = f"figures/cdf_{rec}_p{j}.png"
            atomic_write_bytes(out / name, buf.getvalue())
            names.append(name)
    return names


def sweep_report(out_dir: str | Path, *, figures: bool = True) -> SweepReport:
    """Build the report of a sweep folder from its cell folders (module docstring); writes the figures."""
    out = Path(out_dir)
    man = load_manifest(out)
    rows = _compare(_read_rows(out, man), man)
    figs = _cdf_figures(rows, man, out) if figures else []
    return SweepReport(_summary_csv(rows, man), _report_md(rows, man, figs), tuple(rows), man)


def write_sweep_report(out_dir: str | Path) -> SweepReport:
    """Build and write ``summary.csv``, ``report.md`` and ``figures/`` of a sweep folder (atomically)."""
    from ..results.outputs import atomic_write_text

    out = Path(out_dir)
    rep = sweep_report(out)
    atomic_write_text(out / "summary.csv", rep.summary_csv)
    atomic_write_text(out / "report.md", rep.report_md)
    return rep
