"""PNG plots of a result folder (matplotlib, Agg backend, imported only here).

- ``error_2d.png``: 2D error of each method over time above the LOS / NLOS satellite counts (paper Figs. 6, 10);
- ``skyplot.png``: the satellites' tracks over the recording coloured by class (LOS / NLOS / unknown);
- ``sky_<tow>.png``: sky images with the projected satellites coloured by class (paper Figs. 4, 7), when the
  recording has a camera.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...perception.classes import Visibility

if TYPE_CHECKING:
    from ..pipeline import RunResult, SkySample

__all__ = ["CLASS_COLOURS", "plot_error_timeline", "plot_sky_image", "plot_skyplot", "write_plots"]

CLASS_COLOURS = {
    Visibility.LOS: "#2ca02c",
    Visibility.NLOS: "#d62728",
    Visibility.UNKNOWN: "#7f7f7f",
    Visibility.FOLIAGE: "#ff7f0e",
}
"""Visibility class -> colour: LOS green, NLOS red, unknown grey, foliage orange."""
_CLASS_NAMES = {
    Visibility.LOS: "LOS",
    Visibility.NLOS: "NLOS",
    Visibility.UNKNOWN: "unknown",
    Visibility.FOLIAGE: "foliage",
}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def plot_error_timeline(
    path: Path,
    t_s: np.ndarray,
    errors_2d_m: dict[str, np.ndarray],
    n_los: np.ndarray | None,
    n_nlos: np.ndarray | None,
    n_all: np.ndarray,
    title: str = "",
    xlim: tuple[float, float] | None = None,
) -> Path:
    """2D error [m] per method over time ``t_s`` (E,) above the satellite counts; writes ``path``.

    ``xlim``: time span shown (e.g. the epochs with truth)."""
    plt = _plt()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    for name, e in errors_2d_m.items():
        if np.any(np.isfinite(e)):
            ax.plot(t_s, e, lw=1.0, label=name)
    ax.set_ylabel("2D error (m)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(ncol=4, fontsize=8)
    ax.set_title(title)
    if n_los is not None and n_nlos is not None:
        bx.plot(t_s, n_los, color=CLASS_COLOURS[Visibility.LOS], lw=1.0, label="LOS")
        bx.plot(t_s, n_nlos, color=CLASS_COLOURS[Visibility.NLOS], lw=1.0, label="NLOS")
    bx.plot(t_s, n_all, color="k", lw=0.8, alpha=0.6, label="in view")
    bx.set_ylabel("satellites")
    bx.set_xlabel("time (s)")
    bx.grid(alpha=0.3)
    bx.legend(ncol=3, fontsize=8)
    if xlim is not None:
        ax.set_xlim(*xlim)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_skyplot(
    path: Path, el_rad: np.ndarray, az_rad: np.ndarray, cls: np.ndarray, title: str = ""
) -> Path:
    """Polar skyplot (north up, clockwise, zenith at the centre) of records coloured by class."""
    plt = _plt()
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ok = np.isfinite(el_rad) & np.isfinite(az_rad)
    for vis, colour in CLASS_COLOURS.items():
        sel = ok & (cls == vis)
        if np.any(sel):
            ax.scatter(az_rad[sel], 90.0 - np.degrees(el_rad[sel]), s=4, c=colour, label=_CLASS_NAMES[vis])
    ax.set_rlim(0, 90)
    ax.set_yticks([0, 30, 60, 90])
    ax.set_yticklabels(["90", "60", "30", "0"])
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower left", fontsize=8, bbox_to_anchor=(-0.1, -0.1))
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_sky_image(path: Path, sample: SkySample, title: str = "") -> Path:
    """A sky image with its satellites drawn at their projected pixels, coloured by class."""
    plt = _plt()
    img = sample.image[:, :, ::-1]  # BGR -> RGB
    h, w = img.shape[:2]
    fig = plt.figure(figsize=(6, 6 * h / w))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.imshow(img)
    for (x, y), c, s in zip(sample.pixel_xy, sample.cls, sample.sat, strict=True):
        if math.isfinite(x) and math.isfinite(y):
            colour = CLASS_COLOURS[Visibility(int(c))]
            ax.scatter([x], [y], s=60, facecolors="none", edgecolors=colour, linewidths=2)
            ax.text(x + 6, y - 6, str(s), color=colour, fontsize=8, weight="bold")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.axis("off")
    if title:
        ax.text(5, 15, title, color="w", fontsize=9, bbox={"facecolor": "k", "alpha": 0.5})
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_plots(run: RunResult, out: Path) -> dict[str, Path]:
    """Every plot of a result folder; returns role -> path."""
    from ..pipeline import satellite_counts

    files: dict[str, Path] = {}
    t = run.table
    t_rel = t.tow_s - t.tow_s[0] if t.n_epochs else t.tow_s
    errors = {n: np.hypot(e[:, 0], e[:, 1]) for n, e in run.errors_enu_m.items() if run.results[n].applicable}
    n_all, n_los, n_nlos, _ = satellite_counts(t, run.perception, run.signal_class)
    span = None
    if np.any(run.has_truth) and not np.all(run.has_truth):
        tt = t_rel[run.has_truth]
        pad = 0.02 * max(float(tt[-1] - tt[0]), 1.0)
        span = (float(tt[0]) - pad, float(tt[-1]) + pad)
    files["error_plot"] = plot_error_timeline(
        out / "error_2d.png",
        t_rel,
        errors,
        n_los,
        n_nlos,
        n_all,
        title=f"{run.config.name}: 2D error",
        xlim=span,
    )
    p = run.perception
    cls = p.cls.copy()
    if not p.camera and run.signal_class is not None:
        cls = np.where(run.signal_class == "los", 0, np.where(run.signal_class == "nlos", 1, 2)).astype(
            np.int8
        )
    iv = p.in_view
    files["skyplot"] = plot_skyplot(
        out / "skyplot.png",
        p.el_rad[iv],
        p.az_rad[iv],
        cls[iv],
        title=f"{run.config.name}: satellites in view",
    )
    for k, s in enumerate(run.sky_samples):
        files[f"sky_image_{k}"] = plot_sky_image(
            out / f"sky_{t.tow_s[s.epoch]:.0f}.png", s, title=f"TOW {t.tow_s[s.epoch]:.1f} s"
        )
    return files
