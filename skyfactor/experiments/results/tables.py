"""The paper-style markdown tables of one run (``table.md``), the end-of-run summary, and the comparison
tables ``skyfactor report`` builds from result folders (the folders alone, no re-run)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from ..pipeline import RunResult

__all__ = [
    "FolderMetrics",
    "comparison_tables",
    "positioning_table",
    "result_tables",
    "satellites_table",
    "summary_text",
    "visibility_table",
]


class FolderMetrics(Protocol):
    """What the comparison tables read of a result folder (:class:`~.folder.ResultFolder` has it)."""

    @property
    def path(self) -> Path:
        """The folder."""
        ...

    @property
    def metrics(self) -> dict[str, Any]:
        """Its ``metrics.json``."""
        ...

    @property
    def label(self) -> str:
        """Column label: the dataset name, or the folder name."""
        ...


_POS_ROWS = (
    ("mean_2d_m", "Mean 2D error (m)"),
    ("std_2d_m", "Std 2D error (m)"),
    ("max_2d_m", "Max 2D error (m)"),
    ("rms_2d_m", "RMS 2D error (m)"),
    ("p95_2d_m", "95% 2D error (m)"),
    ("mean_3d_m", "Mean 3D error (m)"),
    ("availability", "Availability"),
    ("epochs_solved", "Epochs solved"),
    ("coverage_95_2d", "Inside the 95% ellipse (2D)"),
    ("mean_nees_2d", "Mean NEES 2D (honest: 2)"),
)


def _fmt(v: Any, key: str = "") -> str:
    if v is None:
        return "n/a"
    if key in ("availability", "coverage_95_2d"):
        return f"{100.0 * float(v):.1f}%"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def _md(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def positioning_table(methods: dict[str, dict[str, Any]]) -> list[str]:
    """The paper's positioning-performance table: metrics as rows, methods as columns."""
    names = list(methods)
    rows = []
    for key, label in _POS_ROWS:
        rows.append([label] + [_fmt(methods[n].get(key), key) for n in names])
    na = [n for n in names if methods[n].get("status") == "not_applicable"]
    out = _md(["", *names], rows)
    for n in na:
        out.append(f"\n`{n}`: not applicable ({methods[n].get('reason', '')})")
    for n in names:
        if methods[n].get("note") and n not in na:
            out.append(f"\n`{n}`: {methods[n]['note']}")
    return out


def satellites_table(sats: dict[str, Any]) -> list[str]:
    """Satellite numbers: LOS / NLOS / all, mean std max min."""
    rows = []
    for k in ("los", "nlos", "all"):
        d = sats.get(k) or {}
        rows.append(
            [k.upper() if k != "all" else "All"] + [_fmt(d.get(s)) for s in ("mean", "std", "max", "min")]
        )
    out = _md(["Satellites", "Mean", "Std", "Max", "Min"], rows)
    out.append(f"\nNLOS fraction: {_fmt(sats.get('nlos_fraction'))}")
    return out


def visibility_table(vis: dict[str, Any]) -> list[str]:
    """Visibility accuracy: LOS / NLOS accuracy and totals."""
    rows = [
        ["LOS", _fmt(vis.get("los_accuracy"), "availability"), _fmt(vis.get("los_total"))],
        ["NLOS", _fmt(vis.get("nlos_accuracy"), "availability"), _fmt(vis.get("nlos_total"))],
    ]
    return _md(["Truth class", "Classified correctly", "Satellites"], rows)


def result_tables(run: RunResult, max_examples: int = 10) -> str:
    """``table.md`` of one run: positioning, satellite numbers, visibility, NLOS correction examples."""
    from ...perception.classes import Visibility
    from ..pipeline import satellite_counts

    m = run.metrics
    lines = [f"# {run.config.name}", ""]
    lines.append(
        f"{m['epochs']} epochs evaluated ({int(run.has_truth.sum())} with truth, {run.table.n_epochs} in the "
        f"recording); systems {','.join(run.wls_settings.systems)}."
    )
    lines += ["", "## Positioning performance", ""]
    lines += positioning_table(m["methods"])
    if "wls-nc" in m["methods"]:
        policy = str(getattr(run.settings.nc_uncorrected, "value", run.settings.nc_uncorrected))
        lines.append(
            f"\nwls-nc: detected NLOS satellites without a LiDAR delay are `{policy}` "
            "(setting `nc_uncorrected`: keep, exclude, or exclude-if-redundant: excluded where the epoch keeps two "
            "degrees of freedom without them, kept elsewhere)."
        )
    _, _, _, src = satellite_counts(run.table, run.perception, run.signal_class)
    lines += ["", f"## Satellite numbers (classes from: {src})", ""]
    lines += satellites_table(m["satellites"])
    if "visibility" in m:
        lines += ["", "## Visibility accuracy (camera against signal truth)", ""]
        lines += visibility_table(m["visibility"])
    if "nlos_correction" in m:
        nc = m["nlos_correction"]
        lines += ["", "## NLOS correction", ""]
        lines.append(
            f"{nc['count']} corrected NLOS satellites; median |error| {_fmt(nc['median_abs_error_m'])} m, "
            f"mean |error| {_fmt(nc['mean_abs_error_m'])} m."
        )
        if run.signal_nlos_excess_m is not None and run.signal_class is not None:
            p = run.perception
            sel = np.flatnonzero(
                p.in_view
                & (p.cls == Visibility.NLOS)
                & (run.signal_class == "nlos")
                & np.isfinite(p.reflection_delay_m)
            )
            if sel.size:
                pick = sel[np.linspace(0, sel.size - 1, min(max_examples, sel.size)).round().astype(int)]
                rows = []
                for r in pick:
                    ep = int(run.table.epoch_index[r])
                    est, tru = float(p.reflection_delay_m[r]), float(run.signal_nlos_excess_m[r])
                    rows.append(
                        [
                            f"{run.table.tow_s[ep]:.1f}",
                            str(run.table.sat[r]),
                            f"{math.degrees(p.el_rad[r]):.1f}",
                            f"{math.degrees(p.az_rad[r]):.1f}",
                            f"{est:.2f}",
                            f"{p.delay_sigma_m[r]:.2f}",
                            f"{tru:.2f}",
                            f"{est - tru:+.2f}",
                        ]
                    )
                lines += [
                    "",
                    *_md(
                        [
                            "TOW (s)",
                            "Sat",
                            "El (deg)",
                            "Az (deg)",
                            "Estimated (m)",
                            "Sigma (m)",
                            "True (m)",
                            "Error (m)",
                        ],
                        rows,
                    ),
                ]
    lines += ["", "## Timing (s)", ""]
    t = m["timing_s"]
    rows = [["load", f"{t['load']:.2f}"], ["perception", f"{t['perception']:.2f}"]]
    rows += [[f"estimation {k}", f"{v:.2f}"] for k, v in t["estimation"].items()]
    lines += _md(["Stage", "Wall time"], rows)
    return "\n".join(lines) + "\n"


def summary_text(run: RunResult, out_dir: str | Path | None = None) -> str:
    """The end-of-run summary: one line per method, then where the folder is."""
    m = run.metrics
    n_input = run.table.n_epochs + len(run.table.unreadable)
    lines = [f"{run.config.name}: {m['epochs']} epochs evaluated ({n_input} in the recording)"]
    width = max((len(n) for n in m["methods"]), default=4)
    for name, d in m["methods"].items():
        if d.get("status") == "not_applicable":
            lines.append(f"  {name:<{width}}  not applicable: {d.get('reason', '')}")
            continue
        lines.append(
            f"  {name:<{width}}  mean 2D {_fmt(d['mean_2d_m'])} m  rms {_fmt(d['rms_2d_m'])} m  "
            f"p95 {_fmt(d['p95_2d_m'])} m  availability {_fmt(d['availability'], 'availability')}"
        )
        if d.get("note"):
            lines.append(f"  {'':<{width}}  ({d['note']})")
    notes = run.perception.epoch_note
    n_noted = sum(1 for n in notes if n)
    if run.config.sensors is not None and n_noted:
        lines.append(f"  {n_noted} epoch(s) processed with missing or corrupt sensor data (see epochs.csv)")
    if run.table.unreadable:
        lines.append(
            f"  {len(run.table.unreadable)} input epoch(s) unreadable, not solved (status 'unreadable' in "
            "epochs.csv, reasons in the warnings)"
        )
    if out_dir is not None:
        lines.append(f"-> {out_dir}")
    return "\n".join(lines)


def comparison_tables(folders: Sequence[FolderMetrics]) -> str:
    """Markdown comparing result folders: per metric a table with methods as rows and folders as columns."""
    labels = [f.label for f in folders]
    if len(set(labels)) != len(labels):
        labels = [f"{f.label} [{k + 1}]" for k, f in enumerate(folders)]  # numbered as in the folder table
    methods: list[str] = []
    for f in folders:
        methods += [m for m in f.metrics["methods"] if m not in methods]
    lines = ["# Comparison", ""]
    lines += _md(
        ["#", "Folder", "Dataset", "Epochs"],
        [
            [str(k + 1), str(f.path), str(f.metrics.get("dataset", "")), _fmt(f.metrics.get("epochs"))]
            for k, f in enumerate(folders)
        ],
    )
    for key, label in _POS_ROWS:
        if key == "epochs_solved":
            continue
        rows = []
        for m in methods:
            row = [m]
            for f in folders:
                d = f.metrics["methods"].get(m)
                if d is None:
                    row.append("-")
                elif d.get("status") == "not_applicable":
                    row.append("n/a")
                else:
                    row.append(_fmt(d.get(key), key))
            rows.append(row)
        lines += ["", f"## {label}", "", *_md(["Method", *labels], rows)]
    # ratio to wls, the paper's headline comparison
    if "wls" in methods:
        rows = []
        for m in methods:
            row = [m]
            for f in folders:
                d, b = f.metrics["methods"].get(m), f.metrics["methods"].get("wls")
                v = None if d is None or b is None else d.get("mean_2d_m")
                bv = None if b is None else b.get("mean_2d_m")
                row.append(f"{v / bv:.2f}" if v is not None and bv else "-")
            rows.append(row)
        lines += ["", "## Mean 2D error relative to wls", "", *_md(["Method", *labels], rows)]
    sat_rows = []
    for f, lab in zip(folders, labels, strict=True):
        s = f.metrics.get("satellites") or {}
        sat_rows.append(
            [lab]
            + [_fmt((s.get(k) or {}).get("mean")) for k in ("los", "nlos", "all")]
            + [_fmt(s.get("nlos_fraction"))]
        )
    lines += [
        "",
        "## Satellites (mean per epoch)",
        "",
        *_md(["Folder", "LOS", "NLOS", "All", "NLOS fraction"], sat_rows),
    ]
    vis = [
        (lab, f.metrics["visibility"])
        for f, lab in zip(folders, labels, strict=True)
        if "visibility" in f.metrics
    ]
    if vis:
        rows = [
            [lab, _fmt(v.get("los_accuracy"), "availability"), _fmt(v.get("nlos_accuracy"), "availability")]
            for lab, v in vis
        ]
        lines += ["", "## Visibility accuracy", "", *_md(["Folder", "LOS", "NLOS"], rows)]
    return "\n".join(lines) + "\n"
