"""``dataset.toml`` of a simulated recording (keys documented in the package docstring)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .bag import FRAMES, TOPICS
from .render import camera_from_settings

if TYPE_CHECKING:
    from .simulator import Simulator

__all__ = ["camera_table", "write_dataset_toml"]


def _val(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else "nan"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _table(name: str, items: dict[str, Any]) -> list[str]:
    return [f"[{name}]"] + [f"{k} = {_val(v)}" for k, v in items.items()] + [""]


def camera_table(sim: Simulator) -> dict[str, Any]:
    """The ``[camera]`` table: model name and its parameters at the rendered size, plus the mount."""
    cs = sim.scene.camera
    cam = camera_from_settings(cs)
    params = {
        f.name: getattr(cam, f.name)
        for f in dataclasses.fields(cam)  # type: ignore[arg-type]
        if f.name not in ("width", "height")
    }
    out: dict[str, Any] = {"model": cs.model, "width": cam.width, "height": cam.height}
    out.update({k: float(v) for k, v in params.items()})
    out.update(
        {
            "mirrored": cs.mirrored,
            "rotation_deg": float(cs.rotation_deg),
            "rate_hz": float(cs.rate_hz),
            "sky_model": "rendered",
        }
    )
    return out


def _imu_noise(sim: Simulator) -> dict[str, float]:
    """``[imu]`` gravity and white-noise densities of the simulated unit (for the GNSS/INS window)."""
    from .imu import MTI10
    from .trajectory import GRAVITY_MPS2

    imu = sim.scene.imu
    if imu.mems:
        gyro, accel = MTI10.gyro_noise_density_dps_rthz, MTI10.accel_noise_mps2_rthz
    else:  # per-sample sigmas at the sample rate
        gyro, accel = (
            imu.gyro_noise_dps / math.sqrt(imu.rate_hz),
            imu.accel_noise_mps2 / math.sqrt(imu.rate_hz),
        )
    return {"gravity_mps2": GRAVITY_MPS2, "gyro_noise_dps_rthz": gyro, "accel_noise_mps2_rthz": accel}


def write_dataset_toml(sim: Simulator, out_dir: Path, files: dict[str, Path]) -> Path:
    """Write ``out_dir/dataset.toml`` describing the recording; returns its path. With the scene's
    ``[gnss] bag_rawx`` also ``dataset_rawx.toml``: the same, the observations read from the bag's RxmRAWX."""
    scene = sim.scene

    def rel(role: str) -> str:
        return files[role].relative_to(out_dir).as_posix()

    lines = [
        f"# skyfactor simulated recording: scene {scene.name} ({scene.source}), seed {sim.seed}",
        "# body frame: x right, y forward, z up, origin on the ground below the GNSS antenna",
        "",
    ]
    lines += _table(
        "dataset",
        {
            "name": scene.name,
            "obs": rel("obs"),
            "nav": [rel("nav")],
            "systems": list(scene.gnss.systems),
            "simulated": True,
            "seed": sim.seed,
            "scene": scene.source,
        },
    )
    lines += _table(
        "truth",
        {"format": "skyfactor", "path": rel("trajectory"), "signals": rel("signals")},
    )
    if "bag" in files:
        lines += _table("sensors", {"bag": rel("bag"), "format": "ros1"})
        lines += _table("sensors.topics", {role: topic for role, (topic, _) in TOPICS.items()})
        lines += _table("sensors.frames", dict(FRAMES))
        lines += _table("camera", camera_table(sim))
        lines += _table(
            "lidar",
            {
                "model": "velodyne-hdl32e",
                "rate_hz": float(scene.lidar.rate_hz),
                "max_range_m": float(scene.lidar.max_range_m),
                "frame": "x right, y forward, z up (rotated by extrinsics.lidar_yaw_deg about z)",
            },
        )
        lines += _table(
            "imu",
            {
                "rate_hz": float(scene.imu.rate_hz),
                "orientation": "body in ENU, ROS quaternion (x, y, z, w); yaw about up = -heading",
                "heading_noise_deg": float(scene.imu.heading_noise_deg),
                **_imu_noise(sim),
            },
        )
    lines += _table(
        "extrinsics",
        {
            "gnss_antenna_m": [0.0, 0.0, float(scene.motion.antenna_height_m)],
            "camera_m": [float(x) for x in scene.camera.offset_m],
            "camera_rotation_deg": float(scene.camera.rotation_deg),
            "lidar_m": [float(x) for x in scene.lidar.offset_m],
            "lidar_yaw_deg": float(scene.lidar.yaw_deg),
            "imu_m": [0.0, 0.0, 1.0],
        },
    )
    path = out_dir / "dataset.toml"
    path.write_text("\n".join(lines))
    if "bag" in files and scene.gnss.bag_rawx:  # the same recording with the observations read from the bag
        obs_line = f"obs = {_val(rel('obs'))}"
        gnss = _table("gnss", {"source": "bag", "bag": rel("bag"), "topic": "/ublox/rxmraw"})
        at = lines.index("[truth]")
        rawx = [ln for ln in lines[:at] if ln != obs_line] + gnss + lines[at:]
        (out_dir / "dataset_rawx.toml").write_text("\n".join(rawx))
    return path
