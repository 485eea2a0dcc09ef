"""Build a synthetic recording: world, drive, satellites, signals, sensors, written as a real recording."""

from __future__ import annotations

import datetime as _dt
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ...errors import ConfigError
from ...gnss.frames import llh_to_ecef
from ...gnss.rinex_nav import NavData, read_nav, write_nav
from ...gnss.time import datetime_to_gps, gps_leap_seconds
from .gnss_sim import GnssRecording, simulate_gnss
from .orbits import nominal_nav
from .scene import Scene
from .signals import SignalModel
from .trajectory import ImuSamples, Trajectory, generate_trajectory, simulate_imu
from .world import StreetAxis, World, build_world

__all__ = ["SimulationResult", "Simulator", "simulate"]

FloatArray = npt.NDArray[np.float64]

_STREAMS = ("layout", "orbits", "trajectory", "imu", "gnss", "lidar", "camera")


@dataclass(frozen=True)
class SimulationResult:
    """What :func:`simulate` wrote and measured."""

    out_dir: Path
    """The recording folder."""
    files: dict[str, Path]
    """Role (``obs``, ``nav``, ``bag``, ``trajectory``, ``signals``, ``dataset``) -> path."""
    epochs: int
    """GNSS epochs."""
    stats: dict[str, float]
    """Signal statistics over received satellites (``received_mean``, ``los_mean``, ``nlos_mean``,
    ``nlos_fraction``, ``min_los``, ``max_los``)."""
    timing_s: dict[str, float] = field(default_factory=dict)
    """Wall time per stage [s]."""
    size_bytes: int = 0
    """Total size of the recording [bytes]."""


class Simulator:
    """The simulated world of one scene and seed, before anything is written.

    Attributes after construction: ``world``, ``trajectory`` (at the IMU rate), ``nav``, ``model``;
    :meth:`run_gnss` gives the :class:`GnssRecording`.
    """

    def __init__(self, scene: Scene, epochs: int | None = None, seed: int = 0) -> None:
        self.scene = scene
        self.seed = int(seed)
        self.epochs = int(scene.epochs if epochs is None else epochs)
        if self.epochs < 1:
            raise ConfigError(f"epochs must be at least 1, got {self.epochs}")
        children = np.random.SeedSequence(self.seed).spawn(len(_STREAMS))
        self.rngs = {name: np.random.default_rng(c) for name, c in zip(_STREAMS, children, strict=True)}
        if scene.layout_seed is not None:
            self.rngs["layout"] = np.random.default_rng(scene.layout_seed)
        leap = gps_leap_seconds(scene.start_utc)
        week, tow = datetime_to_gps(scene.start_utc + _dt.timedelta(seconds=leap))
        self.week = int(week)
        self.tow0_s = float(math.ceil(tow - 1e-9))
        self.leap_s = leap
        self.origin_llh = np.array([math.radians(scene.lat_deg), math.radians(scene.lon_deg), scene.h_m])
        self.origin_ecef_m = llh_to_ecef(self.origin_llh)
        duration = self.epochs - 1 + 2.0
        self.axis = StreetAxis(
            scene.street_azimuth_rad,
            math.radians(scene.street_meander_deg),
            scene.street_meander_length_m,
            -1000.0,
            max(scene.street_length_m, duration * scene.motion.max_speed_mps) + 1000.0,
        )
        self.trajectory: Trajectory = generate_trajectory(
            scene.motion,
            self.axis,
            duration,
            scene.imu.rate_hz,
            self.rngs["trajectory"],
            max_length_m=scene.street_length_m,
        )
        self.world: World = build_world(scene, self.axis, float(self.trajectory.s_m[-1]), self.rngs["layout"])
        self.nav: NavData
        if scene.gnss.nav:
            self.nav = read_nav(scene.gnss.nav)
        else:
            iono8 = np.concatenate([scene.gnss.iono_alpha, scene.gnss.iono_beta])
            self.nav = nominal_nav(
                tuple(scene.gnss.systems), self.week, self.tow0_s, duration, iono8, self.rngs["orbits"]
            )
        sats = np.array(
            sorted(
                {str(s) for sys, k in self.nav.kepler.items() if sys in scene.gnss.systems for s in k.sat}
            ),
            dtype="<U3",
        )
        if sats.size == 0:
            raise ConfigError(
                f"scene {scene.source}: the navigation data has no satellites of {list(scene.gnss.systems)}"
            )
        self.model = SignalModel(
            self.world, self.nav, sats, scene.gnss, self.origin_ecef_m, self.rngs["gnss"]
        )

    def run_gnss(self, noise: bool = True) -> GnssRecording:
        """Simulate the receiver over all epochs."""
        return simulate_gnss(
            self.model,
            self.trajectory,
            self.week,
            self.tow0_s,
            self.epochs,
            self.scene.gnss,
            self.rngs["gnss"],
            noise,
        )

    def imu(self) -> ImuSamples:
        """IMU/AHRS samples over the trajectory."""
        return simulate_imu(self.trajectory, self.scene.imu, float(self.origin_llh[0]), self.rngs["imu"])

    def run_date_utc(self) -> _dt.datetime:
        """A fixed 'file creation' date derived from the scene (keeps outputs byte-identical per seed)."""
        return self.scene.start_utc.replace(microsecond=0)


def signal_stats(rec: GnssRecording) -> dict[str, float]:
    """Counts per epoch of received, LOS and NLOS satellites, and the NLOS fraction of received ones."""
    from .signals import SignalClass

    e = rec.tow_s.shape[0]
    los = np.bincount(rec.epoch_index[rec.cls == int(SignalClass.LOS)], minlength=e)
    nlos = np.bincount(rec.epoch_index[rec.cls == int(SignalClass.NLOS)], minlength=e)
    total = los + nlos
    return {
        "received_mean": float(total.mean()),
        "los_mean": float(los.mean()),
        "nlos_mean": float(nlos.mean()),
        "nlos_fraction": float(nlos.sum() / max(total.sum(), 1)),
        "min_los": float(los.min()),
        "max_los": float(los.max()),
        "epochs_0_2_los": float(np.sum(los <= 2)),
    }


def write_nav_fixed(path: Path, nav: NavData, run_date_utc: _dt.datetime) -> None:
    """:func:`write_nav` with the PGM / RUN BY / DATE line pinned to ``run_date_utc`` (byte-identical output)."""
    write_nav(path, nav)
    lines = path.read_text().split("\n")
    for i, ln in enumerate(lines[:5]):
        if ln[60:].startswith("PGM / RUN BY / DATE"):
            date = run_date_utc.strftime("%Y%m%d %H%M%S UTC")
            lines[i] = f"{'skyfactor':<20}{'':<20}{date:<20}{'PGM / RUN BY / DATE':<20}".rstrip()
    path.write_text("\n".join(lines))


def simulate(
    scene: Scene,
    out_dir: str | Path,
    epochs: int | None = None,
    seed: int = 0,
    sensors: bool = True,
) -> SimulationResult:
    """Simulate ``scene`` and write the recording into ``out_dir`` (see the package docstring for files)."""
    from .recording import write_recording

    t0 = time.perf_counter()
    sim = Simulator(scene, epochs, seed)
    t1 = time.perf_counter()
    rec = sim.run_gnss()
    t2 = time.perf_counter()
    result = write_recording(sim, rec, Path(out_dir), sensors=sensors)
    t3 = time.perf_counter()
    timing = {"setup": t1 - t0, "gnss": t2 - t1, **result.timing_s, "total": t3 - t0}
    return SimulationResult(
        result.out_dir, result.files, result.epochs, result.stats, timing, result.size_bytes
    )
