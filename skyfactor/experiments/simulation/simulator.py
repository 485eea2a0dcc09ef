"""The simulated world of one scene and seed, before anything is written: the world model of the simulator.

:class:`Simulator` builds the street and its buildings (:mod:`.world`), the drive (:mod:`.trajectory`), the
satellites (:mod:`.orbits`, or a scene's nav file) and the signal model (:mod:`.signals`) from independent
random streams; :meth:`Simulator.run_gnss` runs the receiver (:mod:`.gnss_sim`). It imports no writer: the
writers (:mod:`.recording`, :mod:`.bag`, :mod:`.dataset`) read it, and the driver :func:`.simulate.simulate`
joins the two.
"""

from __future__ import annotations

import datetime as _dt
import math

import numpy as np

from ...errors import ConfigError
from ...gnss.frames import llh_to_ecef
from ...gnss.rinex_nav import NavData, read_nav
from ...gnss.time import datetime_to_gps, gps_leap_seconds
from .budget import CalibrationErrors, draw_calibration
from .gnss_sim import GnssRecording, simulate_gnss
from .orbits import nominal_nav
from .scene import Scene
from .signals import SignalModel
from .trajectory import ImuSamples, Trajectory, generate_trajectory, simulate_imu
from .world import StreetAxis, World, build_world

__all__ = ["STREAMS", "Simulator"]

STREAMS = (
    "layout",
    "orbits",
    "trajectory",
    "imu",
    "gnss",
    "lidar",
    "camera",
    "errors",
    "calibration",
    "receiver",
)
"""The independent random streams spawned from the seed, in spawn order (changing it changes every recording;
streams appended at the end leave the earlier ones as they were)."""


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
        children = np.random.SeedSequence(self.seed).spawn(len(STREAMS))
        self.rngs = {name: np.random.default_rng(c) for name, c in zip(STREAMS, children, strict=True)}
        if scene.layout_seed is not None:
            self.rngs["layout"] = np.random.default_rng(scene.layout_seed)
        leap = gps_leap_seconds(scene.start_utc)
        week, tow = datetime_to_gps(scene.start_utc + _dt.timedelta(seconds=leap))
        self.week = int(week)
        self.tow0_s = float(math.ceil(tow - 1e-9))
        self.leap_s = leap
        self.origin_llh = np.array([math.radians(scene.lat_deg), math.radians(scene.lon_deg), scene.h_m])
        self.origin_ecef_m = llh_to_ecef(self.origin_llh)
        rx = scene.receiver
        duration = (self.epochs - 1) * (
            1.0 / rx.rate_hz + rx.late_epoch_s * (rx.late_epoch_probability > 0)
        ) + 2.0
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
            self.world,
            self.nav,
            sats,
            scene.gnss,
            self.origin_ecef_m,
            self.rngs["gnss"],
            errors=scene.errors,
            errors_rng=self.rngs["errors"],
            t0_tow_s=self.tow0_s,
        )
        self.calibration: CalibrationErrors = draw_calibration(scene.errors, self.rngs["calibration"])
        """True minus calibrated camera and LiDAR parameters (``dataset.toml`` holds the calibrated ones)."""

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
            receiver=self.scene.receiver,
            errors=self.scene.errors,
            rng_receiver=self.rngs["receiver"],
        )

    def imu(self) -> ImuSamples:
        """IMU/AHRS samples over the trajectory (with the MEMS errors of :mod:`.imu` when ``[imu] mems``)."""
        settings = self.scene.imu
        if not settings.mems:
            return simulate_imu(self.trajectory, settings, float(self.origin_llh[0]), self.rngs["imu"])
        from .imu import with_mems_errors

        return with_mems_errors(self.trajectory, settings, float(self.origin_llh[0]), self.rngs["imu"])

    def run_date_utc(self) -> _dt.datetime:
        """A fixed 'file creation' date derived from the scene (keeps outputs byte-identical per seed)."""
        return self.scene.start_utc.replace(microsecond=0)
