"""Fish-eye sky images rendered by ray casting through the camera model's ``unproject``.

Every pixel's direction comes from :meth:`skyfactor.perception.camera.CameraModel.unproject`, goes through
the mount (:class:`~skyfactor.perception.camera.CameraMount`) and the true vehicle heading into ENU, and is
cast against the world, so rendering and perception share one geometry; the camera rendered is the true one,
which differs from the calibrated one in ``dataset.toml`` by the scene's calibration error
(:func:`true_camera`). Shading: a sky brightness gradient
(bright near the horizon), the sun disc with glare, drifting clouds, sunlit/shaded facades with window grids,
glass facades mirroring the sky, trees, buses, then vignetting, sensor noise and JPEG compression.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...perception.camera import CameraMount, camera_to_body
from ...perception.camera_models import (
    CameraModel,
    EquidistantCamera,
    KannalaBrandtCamera,
    OmniRadtanCamera,
    PaperCamera,
)
from .budget import CalibrationErrors
from .scene import CameraSettings
from .world import Surface, World

__all__ = ["Renderer", "camera_from_settings", "sun_direction_enu", "true_camera"]

FloatArray = npt.NDArray[np.float64]


def camera_from_settings(cs: CameraSettings) -> CameraModel:
    """The camera model a scene asks for, at the rendered size."""
    w = int(cs.size_px)
    if cs.model == "paper":
        f = cs.f_paper_px * w / cs.reference_height_px
        return PaperCamera(f_px=f, cx=(w - 1) / 2.0, cy=(w - 1) / 2.0, width=w, height=w)
    if cs.model == "equidistant":
        return EquidistantCamera(f_px=w / math.pi, cx=(w - 1) / 2.0, cy=(w - 1) / 2.0, width=w, height=w)
    if cs.model == "kannala-brandt":
        f = w / math.pi * 1.02
        return KannalaBrandtCamera(
            fx=f, fy=f, cx=(w - 1) / 2.0, cy=(w - 1) / 2.0, width=w, height=w, k1=-0.02, k2=0.002
        )
    omni = OmniRadtanCamera(1.5877, 1308.2, 1318.7, 1221.9, 1052.0, 2448, 2048)
    return omni.scaled(w, round(w * 2048 / 2448))


def true_camera(cam: CameraModel, calibration: CalibrationErrors) -> CameraModel:
    """The camera as it really is: the calibrated model ``cam`` with the focal length(s) scaled by
    ``camera_focal_scale`` and the principal point shifted by ``camera_principal_point_px`` (given at the 2048 px
    reference height, scaled to ``cam``'s height)."""
    names = {f.name for f in dataclasses.fields(cam)}  # type: ignore[arg-type]
    change: dict[str, float] = {}
    for name in ("f_px", "fx", "fy", "fu", "fv"):
        if name in names:
            change[name] = float(getattr(cam, name)) * calibration.camera_focal_scale
    s = cam.height / 2048.0
    dx, dy = calibration.camera_principal_point_px
    for name, d in (("cx", dx), ("cu", dx), ("cy", dy), ("cv", dy)):
        if name in names:
            change[name] = float(getattr(cam, name)) + d * s
    return dataclasses.replace(cam, **change)  # type: ignore[type-var]


def sun_direction_enu(utc: _dt.datetime, lat_rad: float, lon_rad: float) -> FloatArray:
    """Unit ENU vector towards the sun (NOAA's low-precision formulae, ~0.5 deg)."""
    doy = utc.timetuple().tm_yday
    hour = utc.hour + utc.minute / 60.0 + utc.second / 3600.0
    g = 2 * math.pi / 365.0 * (doy - 1 + (hour - 12) / 24.0)
    eqtime = 229.18 * (
        0.000075
        + 0.001868 * math.cos(g)
        - 0.032077 * math.sin(g)
        - 0.014615 * math.cos(2 * g)
        - 0.040849 * math.sin(2 * g)
    )
    decl = (
        0.006918 - 0.399912 * math.cos(g) + 0.070257 * math.sin(g) - 0.006758 * math.cos(2 * g)
        + 0.000907 * math.sin(2 * g) - 0.002697 * math.cos(3 * g) + 0.00148 * math.sin(3 * g)
    )  # fmt: skip
    tst = hour * 60.0 + eqtime + 4.0 * math.degrees(lon_rad)
    ha = math.radians(tst / 4.0 - 180.0)
    sin_el = math.sin(lat_rad) * math.sin(decl) + math.cos(lat_rad) * math.cos(decl) * math.cos(ha)
    el = math.asin(max(-1.0, min(1.0, sin_el)))
    az = (
        math.atan2(math.sin(ha), math.cos(ha) * math.sin(lat_rad) - math.tan(decl) * math.cos(lat_rad))
        + math.pi
    )
    return np.array([math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el)])


def _value_noise(x: FloatArray, y: FloatArray, grid: FloatArray) -> FloatArray:
    """Bilinear value noise from a periodic random grid."""
    n = grid.shape[0]
    xi, yi = np.floor(x), np.floor(y)
    fx, fy = x - xi, y - yi
    fx, fy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    x0, y0 = xi.astype(np.int64) % n, yi.astype(np.int64) % n
    x1, y1 = (x0 + 1) % n, (y0 + 1) % n
    a, b = grid[x0, y0], grid[x1, y0]
    c, d = grid[x0, y1], grid[x1, y1]
    return np.asarray((a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy)


@dataclass
class Renderer:
    """Renders sky images of one scene (the per-pixel camera directions are computed once)."""

    world: World
    settings: CameraSettings
    sun_enu: FloatArray
    rng: np.random.Generator
    calibration: CalibrationErrors | None = None
    """Render with the true camera (:func:`true_camera`, rotation off by ``camera_rotation_deg``) instead of
    the calibrated one of ``settings`` (None: the calibrated one is the truth)."""

    def __post_init__(self) -> None:
        cal = self.calibration
        self.camera = camera_from_settings(self.settings)
        rotation_deg = self.settings.rotation_deg
        if cal is not None:
            self.camera = true_camera(self.camera, cal)
            rotation_deg += cal.camera_rotation_deg
        self.mount = CameraMount(rotation_rad=math.radians(rotation_deg), mirrored=self.settings.mirrored)
        w, h = self.camera.width, self.camera.height
        xs, ys = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pix = np.stack([xs.reshape(-1), ys.reshape(-1)], axis=1)
        d_cam, ok = self.camera.unproject(pix)
        self.valid = ok
        self.sel = np.flatnonzero(ok)
        self.d_body = camera_to_body(d_cam[ok], self.mount).astype(np.float32)
        self.gamma_lut = (np.linspace(0.0, 1.0, 4096) ** (1 / 1.8) * 255.0 + 0.5).astype(np.uint8)
        self.cloud_grid = self.rng.uniform(size=(64, 64))
        self.cloud_grid2 = self.rng.uniform(size=(64, 64))
        cx, cy = self.camera.principal_point
        r = np.hypot(pix[:, 0] - cx, pix[:, 1] - cy)
        self.vignette = (1.0 - 0.35 * (r / (0.5 * max(w, h))) ** 2)[ok].astype(np.float32)
        self.wind = self.rng.uniform(-3.0, 3.0, 2)

    _MAP_H = 192
    _MAP_W = 768
    _MAP_REFRESH_S = 10.0

    def _sky_map(self, t_s: float) -> npt.NDArray[np.float32]:
        """Sky radiance without the sun (MAP_H x MAP_W x 3, elevation 0..90 deg by azimuth 0..360 deg),
        recomputed every ``_MAP_REFRESH_S`` seconds of drive as the clouds drift."""
        key = math.floor(t_s / self._MAP_REFRESH_S)
        cached = getattr(self, "_map_cache", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        t_map = key * self._MAP_REFRESH_S
        el = (np.arange(self._MAP_H) + 0.5) / self._MAP_H * (math.pi / 2)
        az = (np.arange(self._MAP_W) + 0.5) / self._MAP_W * (2 * math.pi)
        eg, ag = np.meshgrid(el, az, indexing="ij")
        d = np.stack([np.cos(eg) * np.sin(ag), np.cos(eg) * np.cos(ag), np.sin(eg)], axis=-1).reshape(-1, 3)
        up = np.clip(d[:, 2], 0.0, 1.0)
        horizon = (1.0 - up) ** 3
        zenith_c = np.array([0.30, 0.50, 0.85])
        horizon_c = np.array([0.82, 0.86, 0.92])
        sky = zenith_c + (horizon_c - zenith_c) * horizon[:, None]
        cov = self.settings.cloud_cover
        if cov > 0.0:
            cos_g = np.clip(d @ self.sun_enu, -1.0, 1.0)
            halo = 0.6 * np.exp(-np.arccos(cos_g) / 0.2)
            u = np.maximum(d[:, 2], 0.03)
            x = d[:, 0] / u * 2.0 + self.wind[0] * t_map / 500.0
            y = d[:, 1] / u * 2.0 + self.wind[1] * t_map / 500.0
            noise = 0.65 * _value_noise(x, y, self.cloud_grid) + 0.35 * _value_noise(
                2.7 * x, 2.7 * y, self.cloud_grid2
            )
            dens = np.clip((noise - (1.0 - cov)) / 0.18, 0.0, 1.0)
            shade = 0.78 + 0.2 * _value_noise(3.3 * x + 7, 3.3 * y, self.cloud_grid2)
            cloud = np.stack([shade, shade, shade * 1.02], axis=1) + 0.3 * halo[:, None]
            sky = sky * (1 - dens[:, None]) + cloud * dens[:, None]
        out = sky.reshape(self._MAP_H, self._MAP_W, 3).astype(np.float32)
        self._map_cache = (key, out)
        return out

    def _sky(self, d: FloatArray, t_s: float) -> FloatArray:
        """Sky radiance (N, 3) along ENU directions ``d`` (linear, ~0-1.5): map lookup plus the sun's glare."""
        m = self._sky_map(t_s)
        el = np.arcsin(np.clip(d[:, 2], 0.0, 1.0))
        az = np.mod(np.arctan2(d[:, 0], d[:, 1]), 2 * math.pi)
        i = np.minimum((el * (self._MAP_H / (math.pi / 2))).astype(np.int64), self._MAP_H - 1)
        j = np.minimum((az * (self._MAP_W / (2 * math.pi))).astype(np.int64), self._MAP_W - 1)
        sky = m[i, j].astype(np.float64)
        cos_g = np.clip(d @ self.sun_enu, -1.0, 1.0)
        gamma = np.arccos(cos_g)
        glare = 3.0 * np.exp(-gamma / 0.02) + 0.6 * np.exp(-gamma / 0.2) + 0.15 * np.exp(-gamma / 0.8)
        return np.asarray(sky + glare[:, None] * np.array([1.0, 0.97, 0.9]))

    def render(self, p_cam_enu_m: FloatArray, heading_rad: float, t_rel_s: float) -> npt.NDArray[np.uint8]:
        """An RGB image (H, W, 3) from the camera at ``p_cam_enu_m`` with the vehicle heading ``heading_rad``."""
        return self.render_with_sky(p_cam_enu_m, heading_rad, t_rel_s)[0]

    def render_with_sky(
        self, p_cam_enu_m: FloatArray, heading_rad: float, t_rel_s: float
    ) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]]:
        """The RGB image of :meth:`render` and its true sky mask (H, W) uint8, 255 = open sky, 0 = anything
        else or outside the camera's field of view (for training and scoring segmentations)."""
        s, c = math.sin(heading_rad), math.cos(heading_rad)
        r_enu_body = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        dv = self.d_body @ r_enu_body.T.astype(np.float32)
        hits = self.world.cast(np.asarray(p_cam_enu_m, dtype=np.float64), dv, t_rel_s, "full")
        hit = np.isfinite(hits.t_m)
        col = np.empty((dv.shape[0], 3), dtype=np.float32)
        col[~hit] = self._sky(dv[~hit].astype(np.float64), t_rel_s)
        if np.any(hit):
            hp = np.asarray(p_cam_enu_m, dtype=np.float32) + dv[hit] * hits.t_m[hit, None].astype(np.float32)
            dh = dv[hit]
            surf = hits.surface[hit]
            nrm = hits.normal[hit].astype(np.float32)
            flip = np.sum(nrm * dh, axis=1) > 0
            nrm[flip] = -nrm[flip]
            sun = self.sun_enu.astype(np.float32)
            light = 0.35 + 0.65 * (
                np.clip(nrm @ sun, 0.0, 1.0) if sun[2] > 0 else np.zeros(hp.shape[0], np.float32)
            )
            out = np.full((hp.shape[0], 3), 0.4, dtype=np.float32)
            fac = self.world.facades
            fidx = hits.facade[hit]
            is_f = np.flatnonzero((surf == int(Surface.FACADE)) & (fidx >= 0))
            if is_f.size and fac.count:
                fi = fidx[is_f]
                p0 = fac.p0_m.astype(np.float32)[fi]
                tg = fac.tangent.astype(np.float32)[fi]
                q = hp[is_f]
                along = (q[:, 0] - p0[:, 0]) * tg[:, 0] + (q[:, 1] - p0[:, 1]) * tg[:, 1]
                z = q[:, 2]
                win = (np.mod(along, 2.8) > 0.5) & (np.mod(z, 3.4) > 1.0) & (z > 4.0)
                glass = fac.material[fi] == 2
                base = fac.shade.astype(np.float32)[fi]
                fcol = base * light[is_f, None]
                mirror = np.flatnonzero(win | glass)
                if mirror.size:
                    dm = dh[is_f][mirror]
                    nm = fac.normal.astype(np.float32)[fi[mirror]]
                    refl = dm - 2.0 * np.sum(dm * nm, axis=1, keepdims=True) * nm
                    sky_refl = self._sky(refl.astype(np.float64), t_rel_s).astype(np.float32)
                    g = glass[mirror]
                    w = win[mirror]
                    gl = 0.42 * sky_refl * (0.8 + 0.2 * w[:, None]) + 0.2 * base[mirror]
                    wi = 0.35 * sky_refl + 0.08
                    fcol[mirror] = np.where(g[:, None], gl, wi)
                out[is_f] = fcol
            for kind, rgb in (
                (Surface.ROOF, (0.5, 0.5, 0.5)),
                (Surface.TREE, (0.16, 0.33, 0.12)),
                (Surface.TRUNK, (0.3, 0.22, 0.15)),
                (Surface.BUS, (0.75, 0.12, 0.1)),
                (Surface.GROUND, (0.35, 0.35, 0.35)),
            ):
                m = np.flatnonzero(surf == int(kind))
                if m.size:
                    col_k = np.asarray(rgb, dtype=np.float32)[None, :] * light[m, None]
                    if kind == Surface.TREE:
                        tex = 0.7 + 0.6 * _value_noise(
                            hp[m, 0] * 2.0, hp[m, 1] * 2.0 + hp[m, 2], self.cloud_grid
                        )
                        col_k = col_k * tex[:, None].astype(np.float32)
                    out[m] = col_k
            col[hit] = out
        img = col.astype(np.float32)
        img *= (self.settings.exposure * self.vignette)[:, None]
        sigma = 0.012 + 0.02 * np.sqrt(np.clip(img, 0.0, None))
        img += sigma * self.rng.standard_normal(img.shape, dtype=np.float32)
        q = (np.clip(img, 0.0, 1.0) * 4095.0).astype(np.int16)
        out8 = np.zeros((self.valid.shape[0], 3), dtype=np.uint8)
        out8[self.sel] = self.gamma_lut[q]
        sky8 = np.zeros(self.valid.shape[0], dtype=np.uint8)
        sky8[self.sel[~hit]] = 255
        shape = (self.camera.height, self.camera.width)
        return out8.reshape(*shape, 3), sky8.reshape(shape)

    def encode_jpeg(self, rgb: npt.NDArray[np.uint8]) -> bytes:
        """JPEG bytes of an RGB image at the configured quality."""
        import cv2

        ok, buf = cv2.imencode(
            ".jpg", rgb[:, :, ::-1], [int(cv2.IMWRITE_JPEG_QUALITY), int(self.settings.jpeg_quality)]
        )
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        return bytes(buf.tobytes())
