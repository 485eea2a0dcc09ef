"""Sky camera frames and mount, and the mapping between sky directions (elevation, azimuth) and pixels.

Frames and conventions (defined here once; the rest of skyfactor refers to this docstring)
-----------------------------------------------------------------------------------------
- **Pixels**: ``(x, y)`` with x to the right and y down, integer values at pixel *centres* (the OpenCV and
  Kalibr convention), so a ``width x height`` image spans ``[-0.5, width - 0.5] x [-0.5, height - 0.5]``.
- **Camera frame** ``c``: right-handed, ``z_c`` along the optical axis (towards the zenith for a sky camera),
  ``x_c`` towards image right, ``y_c`` towards image down. A direction at angle ``theta`` from the axis and
  angle ``phi = atan2(y_c, x_c)`` around it lands at ``(cx + r(theta) cos phi, cy + r(theta) sin phi)`` for
  the radially symmetric models, with ``r(theta)`` the model's radial law.
- **Local level frame** ENU (east, north, up). A satellite at elevation ``el`` and azimuth ``az`` (clockwise
  from north, the :func:`skyfactor.gnss.frames.el_az` convention) has direction
  ``(cos el sin az, cos el cos az, sin el)``; ``theta = 90 deg - el`` for an untilted zenith camera.
- **Vehicle (body) frame** ``b``: x right, y forward, z up (the LiDAR convention). The vehicle / AHRS heading
  ``psi`` is the azimuth of ``y_b`` (clockwise from north); roll and pitch are neglected (use the mount's tilt
  for a known static tilt).
- **Mount** (:class:`CameraMount`): the camera's rotation ``rotation_rad`` about its own axis, an optional
  small tilt, and the image handedness. With the default mount, image "up" is vehicle forward and the image
  is *mirrored* like a skyplot seen from above (vehicle right on image right), which is exactly the paper's
  eqs. 3-4 (Bai, Wen, Hsu 2020)::

      x = cx + d sin(az - psi + rotation),     y = cy - d cos(az - psi + rotation),     d = r(90 deg - el)

  so a satellite due north seen with heading 90 deg (vehicle facing east) appears left of centre. A raw image
  from a physical upward-looking camera is *not* mirrored (vehicle right appears on image left when image up
  is forward); use ``CameraMount(mirrored=False)`` for such images (for example UrbanLoco's Hong Kong camera).
  Positive ``rotation_rad`` turns the image content clockwise on the screen.

Where things live: the intrinsic models (:class:`PaperCamera`, :class:`EquidistantCamera`,
:class:`KannalaBrandtCamera`, :class:`OmniRadtanCamera`, :data:`DEFAULT_CAMERA`) in
:mod:`skyfactor.perception.camera_models`; Kalibr files and :func:`camera_problems` in
:mod:`skyfactor.perception.camera_calibration`; the mount and the sky direction <-> pixel mapping here. The
public names of both are re-exported here, so ``from skyfactor.perception.camera import PaperCamera`` keeps
working.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .camera_calibration import MAX_DISTORTION, MAX_IMAGE_SIDE_PX, camera_problems, load_kalibr_camera
from .camera_models import (
    DEFAULT_CAMERA,
    CameraModel,
    EquidistantCamera,
    KannalaBrandtCamera,
    OmniRadtanCamera,
    PaperCamera,
    local_scale_px_per_rad,
)

__all__ = [
    "DEFAULT_CAMERA",
    "MAX_DISTORTION",
    "MAX_IMAGE_SIDE_PX",
    "CameraModel",
    "CameraMount",
    "EquidistantCamera",
    "KannalaBrandtCamera",
    "OmniRadtanCamera",
    "PaperCamera",
    "body_to_camera",
    "camera_problems",
    "camera_to_body",
    "enu_to_body",
    "heading_rate_px_per_rad",
    "load_kalibr_camera",
    "local_scale_px_per_rad",
    "pixel_to_el_az",
    "sky_direction_to_pixel",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class CameraMount:
    """How the sky camera sits on the vehicle (see the module docstring for the frames).

    ``d_c = M R_z(-rotation) R_tilt^T d_b`` with ``R_tilt = R_y(tilt_right) R_x(-tilt_forward)`` and
    ``M = diag(1, -1, 1)`` when ``mirrored`` (the paper's skyplot-like image) else ``diag(-1, -1, 1)``.
    """

    rotation_rad: float = 0.0
    """Rotation about the optical axis, added to ``az - psi`` in eqs. 3-4 [rad]; positive turns the image
    content clockwise on the screen."""
    tilt_forward_rad: float = 0.0
    """Optical axis tilted from the vehicle's up towards its forward direction [rad] (small)."""
    tilt_right_rad: float = 0.0
    """Optical axis tilted from the vehicle's up towards its right [rad] (small)."""
    mirrored: bool = True
    """True: the paper's convention (vehicle right on image right, image up = forward). False: a raw image
    of a physical upward-looking camera (vehicle right on image left, image up = forward)."""

    def rotation_cam_body(self) -> FloatArray:
        """The 3x3 matrix ``M R_z(-rotation) R_tilt^T`` taking body directions to camera directions."""
        return _rotation_cam_body(self).copy()

    def _rotation(self) -> FloatArray:
        c, s = math.cos(-self.rotation_rad), math.sin(-self.rotation_rad)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        a = -self.tilt_forward_rad
        rx = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)], [0.0, math.sin(a), math.cos(a)]])
        b = self.tilt_right_rad
        ry = np.array([[math.cos(b), 0.0, math.sin(b)], [0.0, 1.0, 0.0], [-math.sin(b), 0.0, math.cos(b)]])
        m = np.diag([1.0, -1.0, 1.0]) if self.mirrored else np.diag([-1.0, -1.0, 1.0])
        return np.asarray(m @ rz @ (ry @ rx).T)


@functools.lru_cache(maxsize=64)
def _rotation_cam_body(mount: CameraMount) -> FloatArray:
    """:meth:`CameraMount.rotation_cam_body`, computed once per mount (a frozen, hashable dataclass)."""
    return mount._rotation()


def enu_to_body(d_enu: npt.ArrayLike, heading_rad: float) -> FloatArray:
    """Body-frame (x right, y forward, z up) directions of ENU directions ``(N, 3)`` at heading ``psi``."""
    d = np.atleast_2d(np.asarray(d_enu, dtype=np.float64))
    s, c = math.sin(heading_rad), math.cos(heading_rad)
    right = np.array([c, -s, 0.0])
    fwd = np.array([s, c, 0.0])
    r_body_enu = np.stack([right, fwd, np.array([0.0, 0.0, 1.0])])
    return np.asarray(d @ r_body_enu.T)


def body_to_camera(d_body: npt.ArrayLike, mount: CameraMount) -> FloatArray:
    """Camera-frame directions of body-frame directions ``(N, 3)``."""
    return np.asarray(np.atleast_2d(np.asarray(d_body, dtype=np.float64)) @ _rotation_cam_body(mount).T)


def camera_to_body(d_cam: npt.ArrayLike, mount: CameraMount) -> FloatArray:
    """Body-frame directions of camera-frame directions ``(N, 3)`` (inverse of :func:`body_to_camera`)."""
    return np.asarray(np.atleast_2d(np.asarray(d_cam, dtype=np.float64)) @ _rotation_cam_body(mount))


def _sky_dirs_cam(
    el_rad: npt.ArrayLike, az_rad: npt.ArrayLike, heading_rad: float, mount: CameraMount
) -> FloatArray:
    el = np.atleast_1d(np.asarray(el_rad, dtype=np.float64))
    az = np.atleast_1d(np.asarray(az_rad, dtype=np.float64))
    ce = np.cos(el)
    d_enu = np.stack([ce * np.sin(az), ce * np.cos(az), np.sin(el)], axis=-1).reshape(-1, 3)
    return body_to_camera(enu_to_body(d_enu, heading_rad), mount)


def sky_direction_to_pixel(
    camera: CameraModel,
    el_rad: npt.ArrayLike,
    az_rad: npt.ArrayLike,
    heading_rad: float,
    mount: CameraMount = CameraMount(),
) -> tuple[FloatArray, BoolArray]:
    """Pixels ``(N, 2)`` of satellites at ``el_rad``, ``az_rad`` ``(N,)`` seen with vehicle heading ``psi``.

    For an untilted default mount this is the paper's eqs. 3-4. The mask is :meth:`CameraModel.project`'s.
    """
    return camera.project(_sky_dirs_cam(el_rad, az_rad, heading_rad, mount))


def pixel_to_el_az(
    camera: CameraModel,
    pixels: npt.ArrayLike,
    heading_rad: float,
    mount: CameraMount = CameraMount(),
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Elevation, azimuth [rad] (``(N,)``, azimuth in ``[0, 2 pi)``) and validity of pixels ``(N, 2)``."""
    d_cam, ok = camera.unproject(pixels)
    d_body = camera_to_body(d_cam, mount)
    s, c = math.sin(heading_rad), math.cos(heading_rad)
    e = d_body[:, 0] * c + d_body[:, 1] * s
    n = -d_body[:, 0] * s + d_body[:, 1] * c
    el = np.arcsin(np.clip(d_body[:, 2], -1.0, 1.0))
    az = np.mod(np.arctan2(e, n), 2.0 * np.pi)
    return el, az, ok


def heading_rate_px_per_rad(
    camera: CameraModel,
    el_rad: npt.ArrayLike,
    az_rad: npt.ArrayLike,
    heading_rad: float,
    mount: CameraMount = CameraMount(),
    step_rad: float = 1e-5,
) -> FloatArray:
    """``|d pixel / d heading|`` [px per rad] for each satellite ``(N,)``: how far a heading error moves it.

    For the paper's law and an untilted mount this is the radius ``d = 2 f tan(theta / 2)``.
    """
    pp, _ = camera._project(_sky_dirs_cam(el_rad, az_rad, heading_rad + step_rad, mount))
    pm, _ = camera._project(_sky_dirs_cam(el_rad, az_rad, heading_rad - step_rad, mount))
    return np.asarray(np.hypot(pp[:, 0] - pm[:, 0], pp[:, 1] - pm[:, 1]) / (2.0 * step_rad))
