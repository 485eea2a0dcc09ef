"""The 3-D world: buildings (extruded footprints with flat facades), trees, buses and the ground, ray-cast
with open3d's ``RaycastingScene``.

All coordinates are local ENU [m] at the scene origin, ground at ``z = 0``. Every triangle carries a surface
kind (:class:`Surface`), the facade it belongs to (or -1) and the object it belongs to, so that a ray hit
can be shaded (camera), given an intensity (LiDAR) or checked as a reflector (GNSS).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ...errors import ConfigError
from .scene import BuildingSpec, CanyonLayout, Scene, TreeSpec

__all__ = ["Bus", "Facades", "Hits", "StreetAxis", "Surface", "World", "build_world"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

MATERIALS = ("concrete", "tile", "glass")
"""Facade materials, indexed by :attr:`Facades.material`."""


class Surface(enum.IntEnum):
    """What a ray hit."""

    NONE = 0
    FACADE = 1
    ROOF = 2
    TREE = 3
    TRUNK = 4
    BUS = 5
    GROUND = 6


@dataclass(frozen=True)
class Facades:
    """The F vertical facades of all buildings (structure of arrays), candidate specular reflectors."""

    p0_m: FloatArray
    """(F, 3) ENU of the facade's lower start corner [m]."""
    tangent: FloatArray
    """(F, 3) unit horizontal vector along the facade."""
    normal: FloatArray
    """(F, 3) unit outward (street-side) normal."""
    length_m: FloatArray
    """(F,) facade length [m]."""
    height_m: FloatArray
    """(F,) facade height [m]."""
    building: IntArray
    """(F,) index of the building."""
    material: IntArray
    """(F,) index into :data:`MATERIALS`."""
    shade: FloatArray
    """(F, 3) base colour of the facade, RGB 0-1."""
    ids: tuple[str, ...]
    """Facade ids written in the signal truth, ``B<building>F<edge>``."""

    @property
    def count(self) -> int:
        """Number of facades F."""
        return int(self.length_m.shape[0])


@dataclass(frozen=True)
class Bus:
    """A double-decker bus driving along the street at constant speed, wrapping around at the street ends."""

    lane_c_m: float
    """Lateral position of the bus centre (street frame, left positive) [m]."""
    s0_m: float
    """Position along the street at t = 0 [m]."""
    speed_mps: float
    """Signed speed along the street [m/s]."""
    length_m: float = 12.0
    """Bus length [m]."""
    width_m: float = 2.55
    """Bus width [m]."""
    height_m: float = 4.4
    """Bus height [m]."""


@dataclass(frozen=True)
class Hits:
    """Result of casting N rays."""

    t_m: FloatArray
    """(N,) distance to the first hit [m] (inf: none)."""
    surface: IntArray
    """(N,) :class:`Surface` of the hit."""
    facade: IntArray
    """(N,) facade index of the hit or -1."""
    normal: FloatArray
    """(N, 3) surface normal at the hit (unit)."""
    obj: IntArray
    """(N,) building / tree / bus index of the hit or -1."""


class _Mesh:
    """Triangle soup with per-triangle labels."""

    def __init__(self) -> None:
        self.vertices: list[FloatArray] = []
        self.triangles: list[IntArray] = []
        self.surface: list[IntArray] = []
        self.facade: list[IntArray] = []
        self.obj: list[IntArray] = []
        self.n_vertices = 0

    def add(self, v: FloatArray, t: npt.ArrayLike, surface: int, facade: npt.ArrayLike, obj: int) -> None:
        tri = np.asarray(t, dtype=np.int64).reshape(-1, 3)
        self.vertices.append(np.asarray(v, dtype=np.float64).reshape(-1, 3))
        self.triangles.append(tri + self.n_vertices)
        self.n_vertices += int(self.vertices[-1].shape[0])
        self.surface.append(np.full(tri.shape[0], surface, dtype=np.int64))
        self.facade.append(np.broadcast_to(np.asarray(facade, dtype=np.int64), (tri.shape[0],)).copy())
        self.obj.append(np.full(tri.shape[0], obj, dtype=np.int64))

    def arrays(self) -> tuple[FloatArray, IntArray, IntArray, IntArray, IntArray]:
        if not self.triangles:
            z = np.zeros((0, 3))
            e = np.zeros(0, dtype=np.int64)
            return z, np.zeros((0, 3), dtype=np.int64), e, e, e
        return (
            np.concatenate(self.vertices),
            np.concatenate(self.triangles),
            np.concatenate(self.surface),
            np.concatenate(self.facade),
            np.concatenate(self.obj),
        )


def _ccw(fp: FloatArray) -> FloatArray:
    x, y = fp[:, 0], fp[:, 1]
    area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return fp if area2 > 0.0 else fp[::-1].copy()


def _ellipsoid(
    centre: FloatArray, radii: FloatArray, rng: np.random.Generator
) -> tuple[FloatArray, IntArray]:
    """A lumpy ellipsoid (UV sphere, 10 x 16) for a tree canopy."""
    n_lat, n_lon = 10, 16
    lat = np.linspace(-math.pi / 2, math.pi / 2, n_lat + 1)[1:-1]
    lon = np.linspace(0.0, 2 * math.pi, n_lon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    pts = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1).reshape(-1, 3)
    pts = np.vstack([pts, [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]])
    lumps = 1.0 + 0.12 * rng.standard_normal(pts.shape[0])
    v = centre + pts * radii * lumps[:, None]
    tris: list[tuple[int, int, int]] = []
    for i in range(n_lat - 2):
        for j in range(n_lon):
            a, b = i * n_lon + j, i * n_lon + (j + 1) % n_lon
            c, d = a + n_lon, b + n_lon
            tris += [(a, b, d), (a, d, c)]
    south, north = pts.shape[0] - 2, pts.shape[0] - 1
    top = (n_lat - 2) * n_lon
    for j in range(n_lon):
        tris.append((south, (j + 1) % n_lon, j))
        tris.append((north, top + j, top + (j + 1) % n_lon))
    return v, np.asarray(tris, dtype=np.int64)


def _prism(fp: FloatArray, z0: float, z1: float) -> tuple[FloatArray, IntArray, IntArray]:
    """Walls (two triangles per edge, labelled by edge) and a fan-triangulated roof of a convex prism."""
    n = fp.shape[0]
    bottom = np.column_stack([fp, np.full(n, z0)])
    top = np.column_stack([fp, np.full(n, z1)])
    v = np.vstack([bottom, top])
    tris: list[tuple[int, int, int]] = []
    edge: list[int] = []
    for i in range(n):
        j = (i + 1) % n
        tris += [(i, j, n + j), (i, n + j, n + i)]
        edge += [i, i]
    for i in range(1, n - 1):
        tris.append((n, n + i, n + i + 1))
        edge.append(-1)
    return v, np.asarray(tris, dtype=np.int64), np.asarray(edge, dtype=np.int64)


class StreetAxis:
    """The street's centre line: azimuth ``alpha(s) = alpha0 + A sin(2 pi s / L)`` (a gentle meander that
    closes the view along the street, as real streets do), through the origin at ``s = 0``.

    Street-frame points ``(s, c)`` (``c`` positive to the left) map to ENU ``P(s) + c left(s)``.
    """

    def __init__(
        self, azimuth_rad: float, meander_rad: float, meander_length_m: float, s_min_m: float, s_max_m: float
    ) -> None:
        self.azimuth0_rad = azimuth_rad
        self.meander_rad = meander_rad
        self.meander_length_m = max(meander_length_m, 1.0)
        self.s_grid = np.arange(math.floor(s_min_m) - 2.0, math.ceil(s_max_m) + 3.0, 0.5)
        az = self.azimuth_rad(self.s_grid)
        de, dn = np.sin(az), np.cos(az)
        e = np.concatenate([[0.0], np.cumsum(0.5 * (de[1:] + de[:-1]) * np.diff(self.s_grid))])
        n = np.concatenate([[0.0], np.cumsum(0.5 * (dn[1:] + dn[:-1]) * np.diff(self.s_grid))])
        e0, n0 = np.interp(0.0, self.s_grid, e), np.interp(0.0, self.s_grid, n)
        self.e_grid, self.n_grid = e - e0, n - n0

    def azimuth_rad(self, s_m: npt.ArrayLike) -> FloatArray:
        """Azimuth of the axis (clockwise from north) at ``s`` [rad]."""
        s = np.asarray(s_m, dtype=np.float64)
        return np.asarray(
            self.azimuth0_rad + self.meander_rad * np.sin(2 * math.pi * s / self.meander_length_m)
        )

    def curvature_radpm(self, s_m: npt.ArrayLike) -> FloatArray:
        """d azimuth / ds [rad/m]."""
        s = np.asarray(s_m, dtype=np.float64)
        k = 2 * math.pi / self.meander_length_m
        return np.asarray(self.meander_rad * k * np.cos(k * s))

    def to_enu(self, s_m: npt.ArrayLike, c_m: npt.ArrayLike) -> FloatArray:
        """(N, 2) east, north of street-frame points."""
        s = np.atleast_1d(np.asarray(s_m, dtype=np.float64))
        c = np.broadcast_to(np.asarray(c_m, dtype=np.float64), s.shape)
        az = self.azimuth_rad(s)
        e = np.interp(s, self.s_grid, self.e_grid) - c * np.cos(az)
        n = np.interp(s, self.s_grid, self.n_grid) + c * np.sin(az)
        return np.stack([e, n], axis=-1)


_FACADE_COLOURS = {
    "concrete": [(0.62, 0.60, 0.56), (0.70, 0.66, 0.58), (0.55, 0.55, 0.57), (0.72, 0.70, 0.68)],
    "tile": [(0.60, 0.52, 0.45), (0.78, 0.74, 0.66), (0.48, 0.50, 0.55)],
    "glass": [(0.35, 0.45, 0.52), (0.30, 0.38, 0.40), (0.42, 0.50, 0.55)],
}


def _generate_canyon(
    layout: CanyonLayout, length_m: float, rng: np.random.Generator
) -> tuple[list[BuildingSpec], list[TreeSpec], list[tuple[float, float, float, float]]]:
    """Buildings and trees in the street frame (as (s, c) footprints) for both sides of a street."""
    buildings: list[BuildingSpec] = []
    trees: list[TreeSpec] = []
    half = layout.street_width_m / 2.0
    s_start, s_end = -layout.margin_m, length_m + layout.margin_m
    for side, hrange in ((1.0, layout.left_height_m), (-1.0, layout.right_height_m)):
        s = s_start - rng.uniform(0.0, 20.0)
        while s < s_end:
            blen = rng.uniform(*layout.block_length_m)
            depth = rng.uniform(*layout.depth_m)
            setback = rng.uniform(*layout.setback_m)
            if rng.uniform() < layout.low_building_probability:
                height = rng.uniform(*layout.low_height_m)
            else:
                height = rng.uniform(*hrange)
            material = (
                "glass" if rng.uniform() < layout.glass_fraction else str(rng.choice(["concrete", "tile"]))
            )
            c_front = side * (half + setback)
            c_back = side * (half + setback + depth)
            fp = ((s, c_front), (s + blen, c_front), (s + blen, c_back), (s, c_back))
            buildings.append(BuildingSpec(fp, height, material))
            s += blen
            if rng.uniform() < layout.gap_probability:
                s += rng.uniform(*layout.gap_width_m)
            else:
                s += rng.uniform(0.0, 0.6)
        if layout.trees_per_100m > 0.0:
            n_trees = rng.poisson(layout.trees_per_100m * (s_end - s_start) / 100.0)
            for st in np.sort(rng.uniform(s_start, s_end, n_trees)):
                r = rng.uniform(*layout.tree_canopy_radius_m)
                top = rng.uniform(*layout.tree_height_m)
                c = side * (half - rng.uniform(1.5, 2.5))
                trees.append(TreeSpec(float(st), float(c), r, max(2.5, top - 2.0 * r * 0.9), top))
    buses: list[tuple[float, float, float, float]] = []
    for k in range(layout.buses):
        direction = 1.0 if k % 2 == 0 else -1.0
        lane = (half * 0.55 if direction > 0 else -half * 0.3) + rng.uniform(-0.3, 0.3)
        buses.append((lane, rng.uniform(s_start, s_end), direction * rng.uniform(4.0, 9.0), 0.0))
    return buildings, trees, buses


class World:
    """Static meshes plus moving buses, and ray casting against them (open3d ``RaycastingScene``).

    Two static scenes are kept: ``hard`` (buildings: what blocks and reflects GNSS signals) and ``full``
    (buildings, trees, ground: what the camera and LiDAR see). Buses are cast separately per instant.
    """

    def __init__(
        self,
        buildings: list[BuildingSpec],
        trees: list[TreeSpec],
        buses: list[Bus],
        axis: StreetAxis,
        street_length_m: float,
        rng: np.random.Generator,
    ) -> None:
        self.buildings = buildings
        self.trees = trees
        self.buses = buses
        self.axis = axis
        self.street_length_m = street_length_m
        self.bus_offset_m = 0.0
        """Street coordinate where the buses' wrap-around span starts [m]."""
        mesh = _Mesh()
        p0, tan, nor, length, height, bidx, mat, shade, ids = [], [], [], [], [], [], [], [], []
        f_count = 0
        self.roof_height_m = np.array([b.height_m for b in buildings])
        for bi, b in enumerate(buildings):
            fp = _ccw(np.asarray(b.footprint_en_m, dtype=np.float64))
            v, t, edge = _prism(fp, 0.0, b.height_m)
            colours = _FACADE_COLOURS[b.material]
            base = np.asarray(colours[int(rng.integers(len(colours)))]) * rng.uniform(0.9, 1.1)
            n = fp.shape[0]
            for i in range(n):
                a, c = fp[i], fp[(i + 1) % n]
                d = c - a
                ln = float(np.hypot(*d))
                if ln < 1e-6:
                    raise ConfigError(f"building #{bi + 1} has two equal consecutive footprint points")
                p0.append([a[0], a[1], 0.0])
                tan.append([d[0] / ln, d[1] / ln, 0.0])
                nor.append([d[1] / ln, -d[0] / ln, 0.0])  # outward for a counter-clockwise footprint
                length.append(ln)
                height.append(b.height_m)
                bidx.append(bi)
                mat.append(MATERIALS.index(b.material))
                shade.append(np.clip(base, 0.0, 1.0))
                ids.append(f"B{bi:03d}F{i}")
            fac = np.where(edge >= 0, edge + f_count, -1)
            surf_walls = np.where(edge >= 0, int(Surface.FACADE), int(Surface.ROOF))
            mesh_v_start = mesh.n_vertices
            mesh.vertices.append(v)
            mesh.triangles.append(t + mesh_v_start)
            mesh.n_vertices += v.shape[0]
            mesh.surface.append(surf_walls.astype(np.int64))
            mesh.facade.append(fac.astype(np.int64))
            mesh.obj.append(np.full(t.shape[0], bi, dtype=np.int64))
            f_count += n
        self.facades = Facades(
            p0_m=np.asarray(p0, dtype=np.float64).reshape(-1, 3),
            tangent=np.asarray(tan, dtype=np.float64).reshape(-1, 3),
            normal=np.asarray(nor, dtype=np.float64).reshape(-1, 3),
            length_m=np.asarray(length, dtype=np.float64),
            height_m=np.asarray(height, dtype=np.float64),
            building=np.asarray(bidx, dtype=np.int64),
            material=np.asarray(mat, dtype=np.int64),
            shade=np.asarray(shade, dtype=np.float64).reshape(-1, 3),
            ids=tuple(ids),
        )
        self._hard_arrays = mesh.arrays()
        soft = _Mesh()
        for ti, tr in enumerate(trees):
            centre = np.array([tr.east_m, tr.north_m, 0.5 * (tr.canopy_base_m + tr.canopy_top_m)])
            radii = np.array(
                [tr.canopy_radius_m, tr.canopy_radius_m, 0.5 * (tr.canopy_top_m - tr.canopy_base_m)]
            )
            v, t = _ellipsoid(centre, radii, rng)
            soft.add(v, t, int(Surface.TREE), -1, ti)
            ang = np.linspace(0.0, 2 * math.pi, 7, endpoint=False)
            ring = np.column_stack([tr.east_m + 0.18 * np.cos(ang), tr.north_m + 0.18 * np.sin(ang)])
            tv, tt, _ = _prism(ring, 0.0, tr.canopy_base_m + 0.5)
            soft.add(tv, tt, int(Surface.TRUNK), -1, ti)
        self._soft_arrays = soft.arrays()
        self._build_scenes()

    # ------------------------------------------------------------------------------------------------ scenes
    def _build_scenes(self) -> None:
        import open3d

        o3d: Any = open3d
        self._o3d = o3d
        v_h, t_h, s_h, f_h, o_h = self._hard_arrays
        v_s, t_s, s_s, f_s, o_s = self._soft_arrays
        g = 5000.0
        v_g = np.array([[-g, -g, 0.0], [g, -g, 0.0], [g, g, 0.0], [-g, g, 0.0]])
        t_g = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
        self._labels: list[tuple[IntArray, IntArray, IntArray]] = []
        self.hard = o3d.t.geometry.RaycastingScene()
        self.full = o3d.t.geometry.RaycastingScene()
        self.soft = o3d.t.geometry.RaycastingScene()
        # geometry ids: full scene = [hard (0), soft (1), ground (2)] in the order added, empty ones skipped
        self._full_geoms: dict[int, tuple[IntArray, IntArray, IntArray]] = {}
        self._hard_geoms: dict[int, tuple[IntArray, IntArray, IntArray]] = {}
        self._soft_geoms: dict[int, tuple[IntArray, IntArray, IntArray]] = {}
        for v, t, s, f, o, scenes in (
            (v_h, t_h, s_h, f_h, o_h, ((self.full, self._full_geoms), (self.hard, self._hard_geoms))),
            (v_s, t_s, s_s, f_s, o_s, ((self.full, self._full_geoms), (self.soft, self._soft_geoms))),
            (
                v_g,
                t_g,
                np.full(2, int(Surface.GROUND)),
                np.full(2, -1),
                np.full(2, -1),
                ((self.full, self._full_geoms),),
            ),
        ):
            if t.shape[0] == 0:
                continue
            for sc, table in scenes:
                gid = sc.add_triangles(
                    o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(t.astype(np.uint32))
                )
                table[int(gid)] = (s, f, o)

    def _cast(
        self, scene: Any, table: dict[int, tuple[IntArray, IntArray, IntArray]], rays: FloatArray
    ) -> Hits:
        o3d = self._o3d
        n = rays.shape[0]
        if n == 0 or not table:
            return Hits(
                np.full(n, np.inf), np.zeros(n, np.int64), np.full(n, -1), np.zeros((n, 3)), np.full(n, -1)
            )
        ans = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32, copy=False)))
        t = ans["t_hit"].numpy().astype(np.float64)
        gid = ans["geometry_ids"].numpy().astype(np.int64)
        pid = ans["primitive_ids"].numpy().astype(np.int64)
        normal = ans["primitive_normals"].numpy().astype(np.float64)
        surface = np.zeros(n, dtype=np.int64)
        facade = np.full(n, -1, dtype=np.int64)
        obj = np.full(n, -1, dtype=np.int64)
        hit = np.isfinite(t)
        for g, (s, f, o) in table.items():
            sel = hit & (gid == g)
            if np.any(sel):
                surface[sel] = s[pid[sel]]
                facade[sel] = f[pid[sel]]
                obj[sel] = o[pid[sel]]
        return Hits(t, surface, facade, normal, obj)

    def bus_boxes(self, t_s: float) -> list[tuple[FloatArray, IntArray]]:
        """Bus meshes (vertices, triangles) in ENU at time ``t_s`` since the start of the recording."""
        out = []
        span = self.street_length_m
        for bus in self.buses:
            s = bus.s0_m + bus.speed_mps * t_s
            s = ((s % span) if span > 0 else s) + self.bus_offset_m
            hl, hw = bus.length_m / 2.0, bus.width_m / 2.0
            corners_sc = np.array(
                [
                    [s - hl, bus.lane_c_m - hw],
                    [s + hl, bus.lane_c_m - hw],
                    [s + hl, bus.lane_c_m + hw],
                    [s - hl, bus.lane_c_m + hw],
                ]
            )
            en = self.axis.to_enu(corners_sc[:, 0], corners_sc[:, 1])
            v, t, _ = _prism(_ccw(en), 0.25, bus.height_m)
            out.append((v, t))
        return out

    def _bus_scene(self, t_s: float) -> tuple[Any, dict[int, tuple[IntArray, IntArray, IntArray]]]:
        o3d = self._o3d
        sc = o3d.t.geometry.RaycastingScene()
        table: dict[int, tuple[IntArray, IntArray, IntArray]] = {}
        for k, (v, t) in enumerate(self.bus_boxes(t_s)):
            gid = sc.add_triangles(
                o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(t.astype(np.uint32))
            )
            nt = t.shape[0]
            table[int(gid)] = (np.full(nt, int(Surface.BUS)), np.full(nt, -1), np.full(nt, k))
        return sc, table

    @staticmethod
    def _merge(a: Hits, b: Hits) -> Hits:
        take = b.t_m < a.t_m
        if not np.any(take):
            return a
        return Hits(
            np.where(take, b.t_m, a.t_m),
            np.where(take, b.surface, a.surface),
            np.where(take, b.facade, a.facade),
            np.where(take[:, None], b.normal, a.normal),
            np.where(take, b.obj, a.obj),
        )

    def cast(
        self,
        origins_m: npt.ArrayLike,
        dirs: npt.NDArray[np.floating[Any]],
        t_s: float | None,
        what: str = "full",
    ) -> Hits:
        """First hits of rays ``origins + t dirs`` (unit ``dirs``), ``what`` = ``full``, ``hard`` or ``soft``.

        ``t_s`` (seconds since the start) places the buses; ``None`` leaves them out. ``soft`` is trees only.
        """
        o = np.broadcast_to(np.asarray(origins_m, dtype=np.float32), dirs.shape)
        rays = np.concatenate([o, dirs.astype(np.float32, copy=False)], axis=1)
        if what == "full":
            hits = self._cast(self.full, self._full_geoms, rays)
        elif what == "hard":
            hits = self._cast(self.hard, self._hard_geoms, rays)
        elif what == "soft":
            return self._cast(self.soft, self._soft_geoms, rays)
        else:
            raise ValueError(f"unknown ray set {what!r}")
        if t_s is not None and self.buses:
            sc, table = self._bus_scene(t_s)
            hits = self._merge(hits, self._cast(sc, table, rays))
        return hits


def build_world(
    scene: Scene, axis: StreetAxis, trajectory_length_m: float, rng: np.random.Generator
) -> World:
    """The world of a scene: generated canyon (if any) along ``axis`` plus explicit objects.

    ``trajectory_length_m`` is how far the car drives along the street; a generated street covers it plus
    the layout's margins.
    """
    length = scene.street_length_m if scene.street_length_m > 0.0 else trajectory_length_m + 1.0
    buildings: list[BuildingSpec] = []
    trees: list[TreeSpec] = []
    buses: list[Bus] = []
    span = length
    if scene.layout is not None:
        gen_b, gen_t, gen_bus = _generate_canyon(scene.layout, length, rng)
        for b in gen_b:
            sc = np.asarray(b.footprint_en_m)
            fp = axis.to_enu(sc[:, 0], sc[:, 1])
            buildings.append(BuildingSpec(tuple((float(x), float(y)) for x, y in fp), b.height_m, b.material))
        for t in gen_t:
            e, n = axis.to_enu(t.east_m, t.north_m)[0]
            trees.append(TreeSpec(float(e), float(n), t.canopy_radius_m, t.canopy_base_m, t.canopy_top_m))
        span = length + 2.0 * scene.layout.margin_m
        for lane, s0, v, _ in gen_bus:
            buses.append(Bus(lane_c_m=lane, s0_m=s0 + scene.layout.margin_m, speed_mps=v))
    buildings += list(scene.buildings)
    trees += list(scene.trees)
    world = World(buildings, trees, buses, axis, span, rng)
    if scene.layout is not None:
        world.bus_offset_m = -scene.layout.margin_m  # buses wrap around on s in [-margin, length + margin)
    return world
