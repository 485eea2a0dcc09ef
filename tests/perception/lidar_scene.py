"""A tiny ray caster that scans boxes of walls, a ground plane and horizontal plates like a Velodyne HDL-32E.

Test and benchmark helper only (the simulator has its own). Frame: the LiDAR frame, x right, y forward, z up,
sensor at the origin, ground at ``z = -sensor_height_m``. A beam at elevation ``e`` and azimuth ``a``
(clockwise from +y) has the direction ``(cos e sin a, cos e cos a, sin e)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

HDL32E_ELEVATIONS_DEG = np.linspace(-30.67, 10.67, 32)
"""The 32 beam elevations of a Velodyne HDL-32E (1.33 deg apart)."""


@dataclass(frozen=True)
class Wall:
    """A vertical rectangle between horizontal points ``a`` and ``b`` (x, y) from ``z_bottom`` to ``z_top``."""

    a: tuple[float, float]
    b: tuple[float, float]
    z_bottom: float
    z_top: float


@dataclass(frozen=True)
class Plate:
    """A horizontal rectangle ``[x0, x1] x [y0, y1]`` at height ``z`` (a flyover deck, a canopy)."""

    x0: float
    x1: float
    y0: float
    y1: float
    z: float


def scan(
    walls: list[Wall],
    plates: list[Plate] | None = None,
    sensor_height_m: float = 2.0,
    az_step_deg: float = 0.2,
    noise_m: float = 0.02,
    seed: int = 0,
    max_range_m: float = 80.0,
    elevations_deg: npt.ArrayLike = HDL32E_ELEVATIONS_DEG,
) -> FloatArray:
    """Points ``(N, 5)`` x, y, z, intensity, ring of the first return of every beam that hits something.

    Gaussian range noise ``noise_m`` (seeded); beams that hit nothing within ``max_range_m`` give no point.
    """
    rng = np.random.default_rng(seed)
    el = np.radians(np.asarray(elevations_deg, dtype=np.float64))
    az = np.radians(np.arange(0.0, 360.0, az_step_deg))
    E, A = np.meshgrid(el, az, indexing="ij")
    ring = np.broadcast_to(np.arange(el.size)[:, None], E.shape).ravel()
    u = np.stack([np.cos(E) * np.sin(A), np.cos(E) * np.cos(A), np.sin(E)], axis=-1).reshape(-1, 3)
    t_best = np.full(u.shape[0], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_g = np.where(u[:, 2] < 0.0, -sensor_height_m / u[:, 2], np.inf)
        t_best = np.minimum(t_best, t_g)
        for w in walls:
            a, b = np.asarray(w.a, dtype=np.float64), np.asarray(w.b, dtype=np.float64)
            e = b - a
            # Solve t * u_h = a + s e for (t, s): 2x2 by Cramer's rule.
            det = u[:, 0] * (-e[1]) - u[:, 1] * (-e[0])
            t = (a[0] * (-e[1]) - a[1] * (-e[0])) / det
            s = (u[:, 0] * a[1] - u[:, 1] * a[0]) / det
            z = t * u[:, 2]
            ok = (t > 0.0) & (s >= 0.0) & (s <= 1.0) & (z >= w.z_bottom) & (z <= w.z_top)
            t_best = np.minimum(t_best, np.where(ok, t, np.inf))
        for p in plates or []:
            t = p.z / u[:, 2]
            x, y = t * u[:, 0], t * u[:, 1]
            ok = (t > 0.0) & (x >= p.x0) & (x <= p.x1) & (y >= p.y0) & (y <= p.y1)
            t_best = np.minimum(t_best, np.where(ok, t, np.inf))
    hit = t_best <= max_range_m
    t = t_best[hit] + rng.normal(0.0, noise_m, int(hit.sum()))
    pts = u[hit] * t[:, None]
    intensity = rng.integers(0, 100, pts.shape[0]).astype(np.float64)
    return np.column_stack([pts, intensity, ring[hit].astype(np.float64)])


def box_walls(x0: float, x1: float, y0: float, y1: float, z_bottom: float, z_top: float) -> list[Wall]:
    """The four walls of an axis-aligned building footprint."""
    return [
        Wall((x0, y0), (x1, y0), z_bottom, z_top),
        Wall((x1, y0), (x1, y1), z_bottom, z_top),
        Wall((x1, y1), (x0, y1), z_bottom, z_top),
        Wall((x0, y1), (x0, y0), z_bottom, z_top),
    ]
