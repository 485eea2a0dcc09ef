"""Velodyne HDL-32E scans by ray casting: 32 beams from -30.67 to +10.67 deg, full circle.

Points are in the LiDAR frame (x right, y forward, z up for the default mount, the UrbanNav convention;
``yaw_deg`` rotates the sensor about z). Ring 0 is the lowest beam. Intensity is a reflectivity by surface
(facade material, trees, buses, ground) falling off with range, plus noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .scene import LidarSettings
from .world import Surface, World

__all__ = ["HDL32E_ELEVATIONS_DEG", "LidarScan", "scan"]

FloatArray = npt.NDArray[np.float64]

HDL32E_ELEVATIONS_DEG = np.linspace(-30.67, 10.67, 32)
"""Beam elevations of the HDL-32E [deg], ring order (1.333 deg spacing)."""

_REFLECTIVITY = {
    int(Surface.FACADE): 60.0,
    int(Surface.ROOF): 50.0,
    int(Surface.TREE): 25.0,
    int(Surface.TRUNK): 35.0,
    int(Surface.BUS): 110.0,
    int(Surface.GROUND): 12.0,
}


@dataclass(frozen=True)
class LidarScan:
    """One scan of P points (structure of arrays)."""

    xyz_m: npt.NDArray[np.float32]
    """(P, 3) points in the LiDAR frame [m]."""
    intensity: npt.NDArray[np.float32]
    """(P,) intensity 0-255."""
    ring: npt.NDArray[np.uint16]
    """(P,) beam index, 0 = lowest."""


def scan(
    world: World,
    settings: LidarSettings,
    p_body_enu_m: FloatArray,
    heading_rad: float,
    t_rel_s: float,
    rng: np.random.Generator,
    glass_material: int = 2,
) -> LidarScan:
    """A scan from the vehicle at ``p_body_enu_m`` (ground point below the antenna) and heading ``heading_rad``."""
    n_az = round(360.0 / settings.azimuth_resolution_deg)
    az = np.arange(n_az) * (2 * math.pi / n_az)
    el = np.radians(HDL32E_ELEVATIONS_DEG)
    azg, elg = np.meshgrid(az, el, indexing="xy")  # (32, n_az)
    ring = np.repeat(np.arange(32, dtype=np.uint16), n_az)
    # LiDAR frame: azimuth measured from the LiDAR's y (forward) axis, clockwise
    ce = np.cos(elg).reshape(-1)
    d_lidar = np.stack(
        [ce * np.sin(azg.reshape(-1)), ce * np.cos(azg.reshape(-1)), np.sin(elg.reshape(-1))], axis=1
    )
    yaw = math.radians(settings.yaw_deg)
    cy, sy = math.cos(yaw), math.sin(yaw)
    r_body_lidar = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    d_body = d_lidar @ r_body_lidar.T
    s, c = math.sin(heading_rad), math.cos(heading_rad)
    right, fwd = np.array([c, -s, 0.0]), np.array([s, c, 0.0])
    r_enu_body = np.column_stack([right, fwd, [0.0, 0.0, 1.0]])
    d_enu = d_body @ r_enu_body.T
    origin = np.asarray(p_body_enu_m, dtype=np.float64) + r_enu_body @ np.asarray(settings.offset_m)
    hits = world.cast(origin, d_enu, t_rel_s, "full")
    t = hits.t_m + settings.range_noise_m * rng.standard_normal(t_hit_shape := hits.t_m.shape[0])
    keep = (
        np.isfinite(t)
        & (t >= settings.min_range_m)
        & (t <= settings.max_range_m)
        & (rng.uniform(size=t_hit_shape) >= settings.dropout)
    )
    glass = (hits.surface == int(Surface.FACADE)) & (hits.facade >= 0)
    if world.facades.count:
        glass &= world.facades.material[np.maximum(hits.facade, 0)] == glass_material
    keep &= ~(glass & (rng.uniform(size=t_hit_shape) < 0.3))  # glass returns are patchy
    refl = np.array([_REFLECTIVITY.get(int(k), 40.0) for k in range(int(Surface.GROUND) + 1)])
    inten = refl[hits.surface] * np.where(glass, 0.4, 1.0)
    inten = (
        inten * (1.0 + 0.1 * rng.standard_normal(t_hit_shape)) * np.clip(15.0 / np.maximum(t, 1.0), 0.3, 1.5)
    )
    xyz = d_lidar[keep] * t[keep, None]
    return LidarScan(
        xyz_m=xyz.astype(np.float32),
        intensity=np.clip(inten[keep], 0.0, 255.0).astype(np.float32),
        ring=ring[keep],
    )
