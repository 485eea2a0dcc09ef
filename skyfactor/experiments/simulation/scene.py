"""Scene description: where and when, the street and its buildings, the car, the receiver and the sensors.

A scene is a TOML file (see ``scenes/*.toml`` for complete, commented examples). Every table and key is
optional except ``[scene].name``; unknown keys are errors (a typo must not silently fall back to a default).
Lengths in metres, angles in degrees, times in seconds, C/N0 in dB-Hz.

Geometry lives in a local *street frame* (``s`` along the street, ``c`` across it, positive to the left of
the driving direction, ``z`` up, ground at ``z = 0``) which is rotated into the local ENU frame at the scene
origin by ``street_azimuth_deg``. Explicit ``[[buildings]]``, ``[[trees]]`` use ENU coordinates directly.
"""

from __future__ import annotations

import datetime as _dt
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from ...errors import ConfigError

__all__ = [
    "BuildingSpec",
    "CameraSettings",
    "CanyonLayout",
    "ErrorBudget",
    "GnssSettings",
    "ImuSettings",
    "LidarSettings",
    "MotionSettings",
    "ReceiverBehaviour",
    "Scene",
    "TreeSpec",
    "builtin_scene_names",
    "load_scene",
    "parse_scene",
]

Range = tuple[float, float]


@dataclass(frozen=True)
class BuildingSpec:
    """An explicit building: a convex footprint (ENU east/north vertices [m]) extruded to ``height_m``."""

    footprint_en_m: tuple[tuple[float, float], ...]
    """Footprint vertices (east, north) [m], at least 3, in either orientation."""
    height_m: float
    """Roof height above the ground [m]."""
    material: str = "concrete"
    """Facade material: ``concrete``, ``tile`` or ``glass`` (glass reflects more, looks like sky)."""


@dataclass(frozen=True)
class TreeSpec:
    """An explicit tree: trunk at (east, north), a canopy ellipsoid above it."""

    east_m: float
    """Trunk position east [m]."""
    north_m: float
    """Trunk position north [m]."""
    canopy_radius_m: float = 3.0
    """Horizontal canopy radius [m]."""
    canopy_base_m: float = 3.0
    """Height of the canopy's lower edge [m]."""
    canopy_top_m: float = 9.0
    """Height of the canopy's top [m]."""


@dataclass(frozen=True)
class CanyonLayout:
    """Generator of a street canyon: rows of buildings on both sides of a straight street."""

    street_width_m: float = 22.0
    """Facade-to-facade width of the street (before setbacks) [m]."""
    left_height_m: Range = (50.0, 80.0)
    """Building heights on the left side, uniform in [min, max] [m]."""
    right_height_m: Range = (50.0, 80.0)
    """Building heights on the right side [m]."""
    block_length_m: Range = (20.0, 45.0)
    """Building frontage length along the street [m]."""
    depth_m: Range = (18.0, 30.0)
    """Building depth away from the street [m]."""
    setback_m: Range = (0.0, 1.5)
    """Extra distance of a facade behind the street line [m]."""
    gap_probability: float = 0.0
    """Chance that a side street / gap follows a building."""
    gap_width_m: Range = (8.0, 20.0)
    """Width of such gaps [m]."""
    low_building_probability: float = 0.0
    """Chance that a building is a low one (heights from ``low_height_m``)."""
    low_height_m: Range = (8.0, 20.0)
    """Heights of the low buildings [m]."""
    glass_fraction: float = 0.3
    """Fraction of buildings with glass facades."""
    trees_per_100m: float = 0.0
    """Street trees per 100 m and side (on the pavement in front of the facades)."""
    tree_canopy_radius_m: Range = (2.5, 4.5)
    """Canopy radius of generated trees [m]."""
    tree_height_m: Range = (7.0, 12.0)
    """Top height of generated trees [m]."""
    buses: int = 3
    """Number of double-decker buses driving the street."""
    margin_m: float = 80.0
    """Street built beyond both ends of the trajectory [m]."""


@dataclass(frozen=True)
class MotionSettings:
    """The car: speed profile with stops along the street's left lane (Hong Kong drives on the left)."""

    max_speed_mps: float = 12.0
    """Upper limit of the cruise speed [m/s]."""
    cruise_speed_mps: Range = (5.0, 12.0)
    """Cruise speed of each driving phase [m/s]."""
    cruise_duration_s: Range = (15.0, 50.0)
    """Length of each driving phase [s]."""
    stop_probability: float = 0.5
    """Chance that a driving phase ends with a stop."""
    stop_duration_s: Range = (5.0, 25.0)
    """Length of each stop [s]."""
    accel_mps2: float = 1.2
    """Acceleration limit [m/s^2]."""
    decel_mps2: float = 1.8
    """Braking limit [m/s^2]."""
    lane_offset_m: float = 3.5
    """Lane centre, left of the street axis [m]."""
    weave_m: float = 0.4
    """Amplitude of slow lateral weaving in the lane [m]."""
    antenna_height_m: float = 1.9
    """GNSS antenna (and camera) height above the ground [m]."""
    start_s_m: float = 0.0
    """Start position along the street [m]."""


@dataclass(frozen=True)
class GnssSettings:
    """Receiver, signals and error budget."""

    systems: tuple[str, ...] = ("G", "C")
    """Constellations the receiver tracks (RINEX letters; G, C and E have built-in constellations)."""
    nav: str = ""
    """Optional real RINEX navigation file (relative to the scene file); empty: built-in constellations."""
    elevation_mask_deg: float = 15.0
    """Receiver tracking mask: satellites below it are never received [deg]."""
    cn0_zenith_dbhz: float = 48.0
    """LOS C/N0 at the zenith [dB-Hz]."""
    cn0_horizon_dbhz: float = 30.0
    """LOS C/N0 extrapolated to the horizon [dB-Hz]."""
    cn0_sat_sigma_db: float = 1.5
    """Per-satellite constant C/N0 offset, standard deviation [dB]."""
    cn0_noise_db: float = 1.0
    """Epoch-to-epoch C/N0 noise (Gauss-Markov, 5 s) [dB]."""
    cn0_threshold_dbhz: float = 22.0
    """Signals weaker than this are not tracked [dB-Hz]."""
    reflection_loss_db: dict[str, float] = field(
        default_factory=lambda: {"concrete": 9.0, "tile": 7.0, "glass": 4.0}
    )
    """Mean power loss of one specular reflection per facade material [dB]."""
    reflection_pair_sigma_db: float = 3.0
    """Standard deviation of the fixed per satellite-facade part of the reflection loss [dB]."""
    path_loss_db_per_m: float = 0.0
    """Extra loss per metre of excess path [dB/m] (0: the receiver prefers paths by reflection loss only)."""
    reflection_fading_db: float = 3.0
    """Standard deviation of the NLOS fading [dB] (Gauss-Markov, 3 s)."""
    foliage_loss_db: float = 7.0
    """Loss of a path through a tree canopy [dB]."""
    double_bounce: bool = True
    """Also trace two-bounce paths between facades facing each other (for signals without a single bounce)."""
    max_reflection_distance_m: float = 150.0
    """Facades further than this from the receiver are not considered as reflectors [m]."""
    code_noise_floor_m: float = 0.3
    """Pseudorange noise at high C/N0 [m]."""
    code_noise_at_35dbhz_m: float = 1.2
    """Additional pseudorange noise at 35 dB-Hz, scaled by 10^(-(C/N0 - 35) / 20) [m]."""
    multipath_los_m: float = 1.5
    """LOS code multipath at 15 deg elevation and nominal C/N0 (1 sigma, Gauss-Markov 10 s; elevation and
    C/N0 dependence in :class:`.signals.ReceiverErrors`) [m]: 1-2 m for automotive patch antennas at low
    elevation (Groves 2013, Principles of GNSS, INS and Multisensor Navigation, 2nd ed., sec. 10.1)."""
    multipath_nlos_m: float = 2.0
    """NLOS code tracking error on top of the reflection delay at 35 dB-Hz (1 sigma, Gauss-Markov 10 s) [m]."""
    doppler_noise_hz: float = 0.1
    """Doppler noise at 45 dB-Hz, scaled by 10^(-(C/N0 - 45) / 20) [Hz]; NLOS doubles it."""
    clock_bias_s: Range = (-5e-5, 5e-5)
    """Initial receiver clock bias range [s]."""
    clock_drift_sps: Range = (-2e-7, 2e-7)
    """Initial receiver clock drift range [s/s]."""
    clock_drift_rw_sps_per_sqrt_s: float = 2e-10
    """Random walk of the clock drift [s/s/sqrt(s)]."""
    outage_start_s: float = 0.0
    """Start of a GNSS outage (the street passing under a structure) [s after the first epoch]."""
    outage_s: float = 0.0
    """Length of the outage [s] (0: none): no signal is received from ``outage_start_s`` for this long."""
    isb_s: dict[str, Range] = field(default_factory=lambda: {"C": (-3e-8, 3e-8), "E": (-1e-8, 1e-8)})
    """Inter-system bias range per constellation relative to GPS [s] (constant + 0.1 ns/sqrt(s) walk)."""
    iono_alpha: tuple[float, float, float, float] = (1.118e-08, 7.451e-09, -5.961e-08, -5.961e-08)
    """Klobuchar alpha coefficients written into the nav header and used for the simulated delays."""
    iono_beta: tuple[float, float, float, float] = (9.011e04, 4.915e04, -1.311e05, -3.277e05)
    """Klobuchar beta coefficients."""
    humidity: float = 0.7
    """Relative humidity of the Saastamoinen troposphere."""
    bag_rawx: bool = False
    """Also write the observations of ``obs.rnx`` into the sensor bag as ``ublox_msgs/RxmRAWX`` on
    ``/ublox/rxmraw``, one message per epoch (read with ``[gnss] source = "bag"``)."""


@dataclass(frozen=True)
class ErrorBudget:
    """The simulated world's error sources that the receiver's models do not share, each with a switch.

    The receiver corrects the broadcast Klobuchar ionosphere, a standard-atmosphere Saastamoinen troposphere
    and the broadcast orbits and clocks; the truth differs from each by what the literature reports for real
    single-frequency receivers. Random parts are drawn per recording from the seed (stream ``errors``).
    """

    iono: bool = True
    """Truth ionosphere differs from the broadcast Klobuchar model of the nav file (else: equal to it)."""
    iono_residual_fraction: Range = (0.4, 0.6)
    """Residual of the receiver's Klobuchar correction as a fraction of the true vertical delay, drawn per
    recording (uniform), the sign (truth larger or smaller than Klobuchar) too. Klobuchar removes about 50 %
    of the delay RMS at mid latitudes (Klobuchar 1987, IEEE TAES 23(3); Feess and Stephens 1987), 40-60 % in
    global comparisons with GIM (Orus, Hernandez-Pajares et al. 2002, Adv. Space Res. 30(6)), less at low
    latitudes."""
    iono_gradient_per_10deg: Range = (0.3, 0.6)
    """Size of the residual horizontal gradient of the true vertical delay, as a fraction of the delay per
    10 deg of pierce-point latitude, drawn per recording (uniform): Klobuchar's cosine model misses most of
    the latitudinal gradient of the equatorial anomaly and of mid-latitude storms (vTEC gradients of several
    TECU per 10 deg: Klobuchar 1987; Rama Rao et al. 2006, Ann. Geophys. 24). The horizontal error of
    open-sky single-frequency fixes (1.5-3 m, mostly north-south) comes from this term."""
    iono_gradient_azimuth_sigma_deg: float = 30.0
    """Spread of the gradient's direction about north or south (either, drawn per recording) [deg]."""
    iono_structure_fraction: float = 0.15
    """RMS of the spatial and temporal structure (medium- and large-scale travelling disturbances, gradients)
    added to the true vertical delay, as a fraction of it (MSTIDs 0.1-1 TECU, LSTIDs a few TECU:
    Hernandez-Pajares et al. 2006, JGR 111 A07S11)."""
    iono_structure_wavelength_km: Range = (150.0, 1500.0)
    """Horizontal wavelengths of that structure at the pierce points [km]."""
    iono_structure_period_min: Range = (15.0, 90.0)
    """Periods of that structure [min]."""
    tropo: bool = True
    """Truth troposphere from the scene's weather (below) and a different mapping function (else: the
    receiver's standard-atmosphere Saastamoinen)."""
    weather_pressure_hpa: float = 1008.0
    """Surface pressure at the scene's street level [hPa] (the receiver assumes 1013.25 hPa at sea level)."""
    weather_temperature_c: float = 27.0
    """Surface temperature [deg C] (the receiver assumes 15 deg C at sea level)."""
    weather_humidity: float = 0.75
    """Relative humidity 0-1 (the receiver assumes 0.7)."""
    tropo_wet_walk_m_per_sqrt_h: float = 0.02
    """Random walk of the zenith wet delay [m/sqrt(h)] (1-3 cm/sqrt(h) in GNSS meteorology, e.g. Bevis et al.
    1992, JGR 97(D14))."""
    ephemeris: bool = True
    """Broadcast orbits and clocks differ from the truth by a slowly varying signal-in-space range error."""
    sisre_gps_m: float = 0.6
    """SISRE RMS of GPS [m] (0.5-0.7 m: Montenbruck, Steigenberger, Hauschild 2018, GPS Solut. 22:7)."""
    sisre_galileo_m: float = 0.3
    """SISRE RMS of Galileo [m] (0.2-0.3 m since 2018: Montenbruck et al. 2018; EU GSC performance reports)."""
    sisre_bds_meo_m: float = 0.8
    """SISRE RMS of BeiDou MEO [m] (BDS-3 about 0.5 m, BDS-2 about 1 m: Montenbruck et al. 2018; Wu et al.
    2020, GPS Solut. 24:58)."""
    sisre_bds_igso_m: float = 1.2
    """SISRE RMS of BeiDou IGSO [m] (Montenbruck et al. 2018)."""
    sisre_bds_geo_m: float = 1.8
    """SISRE RMS of BeiDou GEO [m] (1.5-2 m: Montenbruck et al. 2018)."""
    sisre_constant_share: float = 0.7
    """Share of the SISRE variance that is constant over a recording (the rest varies with periods of
    ``sisre_period_h``)."""
    sisre_period_h: Range = (1.0, 6.0)
    """Periods of the varying part (ephemeris updates every 1-2 h, orbit-period patterns) [h]."""
    multipath: bool = True
    """Code multipath on LOS signals (``[gnss] multipath_los_m``: elevation and C/N0 dependent)."""
    facade_multipath: bool = True
    """A LOS signal with a valid facade reflection beside it is tracked as the composite: code error of an
    early-late DLL (:func:`.signals.code_multipath_error_m`), several metres in a street canyon, none in open
    sky."""
    multipath_antenna_rejection_db: float = 8.0
    """Antenna gain of a once-reflected (left-hand polarised, from the side) signal below that of the direct
    one, added to the reflection loss for the multipath amplitude [dB] (patch antennas: 5-15 dB of cross-
    polarisation rejection; Groves 2013, sec. 10.1)."""
    correlator_spacing_chips: float = 0.2
    """Early-late spacing of the receiver's code DLL [chips] (0.1 narrow correlator, 1 standard; mass-market
    receivers 0.1-0.5)."""
    nlos_tracking: bool = True
    """Code tracking error on NLOS signals (``[gnss] multipath_nlos_m``, C/N0 dependent)."""
    diffraction: bool = True
    """Knife-edge diffraction at roof edges (ITU-R P.526-15 eq. 31): a direct ray grazing an edge is
    attenuated by J(nu); a direct ray blocked just below an edge is received over it, attenuated, with the
    path's extra length, when no reflection is stronger."""
    diffraction_max_loss_db: float = 20.0
    """Diffracted paths with a larger knife-edge loss are not considered [dB]."""
    calibration: bool = True
    """The camera and LiDAR are rendered with true parameters that differ from the calibrated ones written to
    ``dataset.toml`` by a calibration error (else: the same)."""
    camera_focal_error: float = 0.005
    """Relative error (1 sigma) of the calibrated focal length (0.1-1 % for fish-eye calibrations: Scaramuzza
    et al. 2006; Kalibr's reported uncertainties)."""
    camera_principal_point_error_px: float = 3.0
    """Error (1 sigma, per axis) of the calibrated principal point at the 2048 px reference height [px]."""
    camera_rotation_error_deg: float = 0.5
    """Error (1 sigma) of the calibrated camera rotation about its axis (mount heading) [deg]."""
    lidar_yaw_error_deg: float = 0.3
    """Error (1 sigma) of the calibrated LiDAR yaw [deg] (0.1-0.5 deg for target-less LiDAR-vehicle
    calibration, e.g. Levinson and Thrun 2013)."""
    lidar_offset_error_m: float = 0.02
    """Error (1 sigma, per axis) of the calibrated LiDAR position in the body frame [m]."""


@dataclass(frozen=True)
class ReceiverBehaviour:
    """How the receiver's output differs from an ideal 1 Hz output (behaviours of real recordings)."""

    rate_hz: float = 1.0
    """Output rate of the GNSS epochs [Hz] (1, 5 or 10 for automotive receivers)."""
    late_epoch_probability: float = 0.0
    """Chance that an epoch comes ``late_epoch_s`` late (a 5 Hz receiver's 0.2 s interval becomes 0.3 s)."""
    late_epoch_s: float = 0.1
    """Extra interval of a late epoch [s]."""
    stamp_offset_s: Range = (0.0, 0.0)
    """Offset of the epoch stamps from the whole (1/rate) second, drawn per recording [s] (u-blox receivers
    without clock steering stamp x.997 or x.001 s: the Hong Kong 2019 recording)."""
    clock_jumps: bool = False
    """Millisecond clock jumps (u-blox style): the receiver clock drifts freely and is reset by 1 ms whenever
    its bias exceeds 0.5 ms; all pseudoranges jump by c * 1 ms, Doppler does not."""
    cn0_resolution_dbhz: float = 1.0
    """C/N0 is written rounded to this step [dB-Hz] (1: integers as u-blox RINEX; 0: not rounded)."""


@dataclass(frozen=True)
class CameraSettings:
    """The zenith-pointing fish-eye camera."""

    model: str = "paper"
    """``paper`` (d = 2 f tan(theta/2)), ``equidistant``, ``kannala-brandt`` or ``omni`` (UrbanLoco HK)."""
    size_px: int = 512
    """Rendered image width = height [px] (for ``omni``: width; height keeps the 2448x2048 aspect)."""
    f_paper_px: float = 583.0
    """The paper's focal length at ``reference_height_px`` [px], scaled to the rendered size."""
    reference_height_px: float = 2048.0
    """Image height at which ``f_paper_px`` holds [px]."""
    mirrored: bool = True
    """Image convention (see :class:`skyfactor.perception.camera.CameraMount`): True is the paper's."""
    rotation_deg: float = 0.0
    """Camera rotation about its axis [deg]."""
    rate_hz: float = 1.0
    """Frame rate [Hz]; 1 gives one frame per GNSS epoch."""
    jpeg_quality: int = 88
    """JPEG quality 1-100."""
    cloud_cover: float = 0.35
    """Fraction of the sky covered by clouds, 0-1."""
    exposure: float = 1.0
    """Exposure multiplier."""
    offset_m: tuple[float, float, float] = (0.0, 0.3, 1.9)
    """Camera position in the body frame (x right, y forward, z up above ground) [m]."""


@dataclass(frozen=True)
class LidarSettings:
    """A Velodyne HDL-32E on the roof."""

    rate_hz: float = 1.0
    """Scan rate written to the bag [Hz]; 1 gives one scan per GNSS epoch."""
    azimuth_resolution_deg: float = 0.4
    """Horizontal step between firings [deg] (0.16 at 5 Hz, 0.33 at 10 Hz rotation for the real sensor)."""
    max_range_m: float = 100.0
    """Maximum range [m]."""
    min_range_m: float = 1.0
    """Minimum range [m]."""
    range_noise_m: float = 0.02
    """Range noise standard deviation [m]."""
    dropout: float = 0.02
    """Random fraction of missing returns."""
    offset_m: tuple[float, float, float] = (0.0, 0.0, 2.05)
    """LiDAR position in the body frame (x right, y forward, z up above ground) [m]."""
    yaw_deg: float = 0.0
    """LiDAR yaw about the body z axis [deg] (0: LiDAR x = body x = right, y forward)."""


@dataclass(frozen=True)
class ImuSettings:
    """The 100 Hz IMU with an AHRS orientation output."""

    rate_hz: float = 100.0
    """Sample rate [Hz]."""
    heading_bias_deg: float = 3.0
    """AHRS heading bias magnitude [deg]; the sign is drawn from the seed."""
    heading_noise_deg: float = 0.5
    """AHRS heading noise (Gauss-Markov, 20 s) [deg]."""
    attitude_noise_deg: float = 0.2
    """AHRS roll/pitch noise [deg]."""
    gyro_bias_dps: float = 0.05
    """Gyro bias standard deviation per axis [deg/s]."""
    gyro_noise_dps: float = 0.02
    """Gyro white noise per sample [deg/s]."""
    accel_bias_mps2: float = 0.05
    """Accelerometer bias standard deviation per axis [m/s^2]."""
    accel_noise_mps2: float = 0.03
    """Accelerometer white noise per sample [m/s^2]."""
    mems: bool = False
    """Use the MEMS error model of :mod:`.imu` (Xsens MTi-10 datasheet values: turn-on and in-run biases,
    white noise, vibration) instead of the four figures above."""


@dataclass(frozen=True)
class Scene:
    """A complete scene: place and time, street geometry, motion, receiver and sensors."""

    name: str
    """Scene name (also the dataset name)."""
    description: str = ""
    """Free text."""
    lat_deg: float = 22.2988
    """Scene origin latitude [deg] (Tsim Sha Tsui)."""
    lon_deg: float = 114.1722
    """Scene origin longitude [deg]."""
    h_m: float = 5.0
    """Ellipsoidal height of the street level at the origin [m]."""
    start_utc: _dt.datetime = _dt.datetime(2019, 7, 12, 2, 30, 0)
    """Start of the recording (UTC); the first GNSS epoch is the next whole GPST second."""
    street_azimuth_deg: float = 15.0
    """Driving direction along the street, clockwise from north [deg]."""
    street_meander_deg: float = 0.0
    """Amplitude of the street's slow change of direction [deg] (see :class:`.world.StreetAxis`)."""
    street_meander_length_m: float = 400.0
    """Wavelength of the meander along the street [m]."""
    street_length_m: float = 0.0
    """Street length [m]; 0: long enough for the trajectory plus margins."""
    epochs: int = 300
    """Default number of 1 Hz GNSS epochs."""
    layout: CanyonLayout | None = None
    """Generated canyon, or None for a street with only the explicit objects."""
    layout_seed: int | None = None
    """Seed of the generated geometry; None: derived from the run seed."""
    buildings: tuple[BuildingSpec, ...] = ()
    """Explicit buildings (in addition to generated ones)."""
    trees: tuple[TreeSpec, ...] = ()
    """Explicit trees."""
    motion: MotionSettings = MotionSettings()
    """The car's motion."""
    gnss: GnssSettings = GnssSettings()
    """Receiver and signal settings."""
    camera: CameraSettings = CameraSettings()
    """Sky camera settings."""
    lidar: LidarSettings = LidarSettings()
    """LiDAR settings."""
    imu: ImuSettings = ImuSettings()
    """IMU/AHRS settings."""
    errors: ErrorBudget = ErrorBudget()
    """Error sources of the world that the receiver's models do not share."""
    receiver: ReceiverBehaviour = ReceiverBehaviour()
    """Output rate, epoch stamps, clock jumps and C/N0 resolution of the receiver."""
    source: str = ""
    """Where the scene came from (file path or ``builtin:NAME``)."""

    @property
    def street_azimuth_rad(self) -> float:
        """Driving direction [rad], clockwise from north."""
        return math.radians(self.street_azimuth_deg)


# --------------------------------------------------------------------------------------------------- parsing
_SUB_TABLES: dict[str, type] = {
    "layout": CanyonLayout,
    "motion": MotionSettings,
    "gnss": GnssSettings,
    "camera": CameraSettings,
    "lidar": LidarSettings,
    "imu": ImuSettings,
    "errors": ErrorBudget,
    "receiver": ReceiverBehaviour,
}


def _where(src: str, table: str) -> str:
    return f"scene {src}: [{table}]"


def _coerce(src: str, table: str, key: str, value: Any, default: Any) -> Any:
    """Convert a TOML value to the type of the field's default, with a clear error."""
    where = f"{_where(src, table)} {key}"
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if isinstance(default, int) and not isinstance(default, bool) and key not in ("layout_seed",):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where} must be a number, got {value!r}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, list) or (len(default) and len(value) != len(default) and key != "systems"):
            n = len(default)
            raise ConfigError(f"{where} must be a list of {n} values, got {value!r}")
        if key == "systems":
            return tuple(str(v).strip().upper() for v in value)
        try:
            out = tuple(float(v) for v in value)
        except (TypeError, ValueError):
            raise ConfigError(f"{where} must be a list of numbers, got {value!r}") from None
        if len(out) == 2 and out[0] > out[1] and key.endswith(("_m", "_s", "_mps", "_sps")):
            raise ConfigError(f"{where} is a [min, max] range but min > max: {value!r}")
        return out
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table, got {value!r}")
        merged = dict(default)
        for k, v in value.items():
            if isinstance(v, list):
                merged[k] = tuple(float(x) for x in v)
            else:
                merged[k] = float(v)
        return merged
    return value


def _build(cls: type, src: str, table: str, data: dict[str, Any]) -> Any:
    obj = cls() if cls is not Scene else None
    known = {f.name: f for f in fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in known:
            raise ConfigError(
                f"{_where(src, table)} has unknown key {key!r}; known keys: {', '.join(sorted(known))}"
            )
        default = getattr(obj, key)
        kwargs[key] = _coerce(src, table, key, value, default)
    assert obj is not None
    return replace(obj, **kwargs)


def _parse_utc(src: str, value: Any) -> _dt.datetime:
    if isinstance(value, _dt.datetime):
        return value.replace(tzinfo=None)
    if isinstance(value, str):
        try:
            return _dt.datetime.fromisoformat(value.replace("Z", "")).replace(tzinfo=None)
        except ValueError:
            pass
    raise ConfigError(
        f"scene {src}: [scene] start_utc must be a date-time such as 2019-07-12T02:30:00Z, got {value!r}"
    )


def parse_scene(data: dict[str, Any], source: str = "<dict>") -> Scene:
    """Build a :class:`Scene` from parsed TOML (see the module docstring for the tables)."""
    known_tables = {"scene", "buildings", "trees", *_SUB_TABLES}
    for table in data:
        if table not in known_tables:
            raise ConfigError(
                f"scene {source}: unknown table [{table}]; known tables: {', '.join(sorted(known_tables))}"
            )
    head = dict(data.get("scene", {}))
    if "name" not in head or not isinstance(head["name"], str) or not head["name"]:
        raise ConfigError(f'scene {source}: [scene] needs a non-empty name = "..."')
    scene_fields = {f.name for f in fields(Scene)} - {"layout", "buildings", "trees", "source", *_SUB_TABLES}
    kwargs: dict[str, Any] = {"name": head.pop("name"), "source": source}
    template = Scene(name="_")
    for key, value in head.items():
        if key not in scene_fields:
            raise ConfigError(
                f"scene {source}: [scene] has unknown key {key!r}; known keys: {', '.join(sorted(scene_fields))}"
            )
        if key == "start_utc":
            kwargs[key] = _parse_utc(source, value)
        elif key == "layout_seed":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"scene {source}: [scene] layout_seed must be an integer, got {value!r}")
            kwargs[key] = value
        else:
            kwargs[key] = _coerce(source, "scene", key, value, getattr(template, key))
    for table, cls in _SUB_TABLES.items():
        if table in data:
            if not isinstance(data[table], dict):
                raise ConfigError(f"scene {source}: [{table}] must be a table")
            kwargs[table] = _build(cls, source, table, data[table])
    buildings: list[BuildingSpec] = []
    for i, b in enumerate(data.get("buildings", [])):
        where = f"scene {source}: [[buildings]] #{i + 1}"
        try:
            fp = tuple((float(p[0]), float(p[1])) for p in b["footprint_en_m"])
            height = float(b["height_m"])
        except (KeyError, TypeError, IndexError, ValueError):
            raise ConfigError(
                f"{where} needs footprint_en_m = [[e, n], ...] (at least 3 points) and height_m"
            ) from None
        extra = set(b) - {"footprint_en_m", "height_m", "material"}
        if extra:
            raise ConfigError(f"{where} has unknown keys {sorted(extra)}")
        if len(fp) < 3 or height <= 0.0:
            raise ConfigError(f"{where} needs at least 3 footprint points and a positive height_m")
        material = str(b.get("material", "concrete"))
        if material not in ("concrete", "tile", "glass"):
            raise ConfigError(f"{where} material must be concrete, tile or glass, got {material!r}")
        buildings.append(BuildingSpec(fp, height, material))
    trees: list[TreeSpec] = []
    for i, t in enumerate(data.get("trees", [])):
        try:
            trees.append(TreeSpec(**{k: float(v) for k, v in t.items()}))
        except TypeError as exc:
            raise ConfigError(f"scene {source}: [[trees]] #{i + 1}: {exc}") from None
    kwargs["buildings"] = tuple(buildings)
    kwargs["trees"] = tuple(trees)
    scene = Scene(**kwargs)
    for s in scene.gnss.systems:
        if s not in ("G", "C", "E"):
            raise ConfigError(
                f"scene {source}: [gnss] systems: {s!r} has no built-in constellation; use G, C and/or E"
            )
    _check_errors(source, scene.errors)
    _check_receiver(source, scene.receiver)
    if scene.camera.model not in ("paper", "equidistant", "kannala-brandt", "omni"):
        raise ConfigError(
            f"scene {source}: [camera] model must be paper, equidistant, kannala-brandt or omni, "
            f"got {scene.camera.model!r}"
        )
    return scene


def _check_errors(src: str, e: ErrorBudget) -> None:
    """Ranges of the ``[errors]`` keys (one-line ConfigError naming the key)."""
    where = _where(src, "errors")
    lo, hi = e.iono_residual_fraction
    if not (0.0 <= lo <= hi < 0.95):
        raise ConfigError(f"{where} iono_residual_fraction must be [min, max] within 0..0.95, got {[lo, hi]}")
    if not (0.0 <= e.weather_humidity <= 1.0):
        raise ConfigError(f"{where} weather_humidity must be within 0..1, got {e.weather_humidity}")
    if not (500.0 <= e.weather_pressure_hpa <= 1100.0):
        raise ConfigError(
            f"{where} weather_pressure_hpa must be within 500..1100 hPa, got {e.weather_pressure_hpa}"
        )
    if not (-60.0 <= e.weather_temperature_c <= 60.0):
        raise ConfigError(
            f"{where} weather_temperature_c must be within -60..60 deg C, got {e.weather_temperature_c}"
        )
    if not (0.0 <= e.sisre_constant_share <= 1.0):
        raise ConfigError(f"{where} sisre_constant_share must be within 0..1, got {e.sisre_constant_share}")
    for name in (
        "iono_structure_fraction",
        "iono_gradient_azimuth_sigma_deg",
        "tropo_wet_walk_m_per_sqrt_h",
        "sisre_gps_m",
        "sisre_galileo_m",
        "sisre_bds_meo_m",
        "sisre_bds_igso_m",
        "sisre_bds_geo_m",
        "diffraction_max_loss_db",
        "correlator_spacing_chips",
        "multipath_antenna_rejection_db",
        "camera_focal_error",
        "camera_principal_point_error_px",
        "camera_rotation_error_deg",
        "lidar_yaw_error_deg",
        "lidar_offset_error_m",
    ):
        v = getattr(e, name)
        if not (math.isfinite(v) and v >= 0.0):
            raise ConfigError(f"{where} {name} must be a finite number >= 0, got {v}")
    g_lo, g_hi = e.iono_gradient_per_10deg
    if not (0.0 <= g_lo <= g_hi <= 1.0):
        raise ConfigError(
            f"{where} iono_gradient_per_10deg must be [min, max] within 0..1, got {[g_lo, g_hi]}"
        )
    for name in ("iono_structure_wavelength_km", "iono_structure_period_min", "sisre_period_h"):
        a, b = getattr(e, name)
        if not (0.0 < a <= b):
            raise ConfigError(f"{where} {name} must be a [min, max] range of positive numbers, got {[a, b]}")


def _check_receiver(src: str, r: ReceiverBehaviour) -> None:
    """Ranges of the ``[receiver]`` keys (one-line ConfigError naming the key)."""
    where = _where(src, "receiver")
    if not (math.isfinite(r.rate_hz) and 0.01 <= r.rate_hz <= 50.0):
        raise ConfigError(f"{where} rate_hz must be within 0.01..50 Hz, got {r.rate_hz}")
    if not (0.0 <= r.late_epoch_probability <= 1.0):
        raise ConfigError(
            f"{where} late_epoch_probability must be within 0..1, got {r.late_epoch_probability}"
        )
    if not (0.0 <= r.late_epoch_s <= 10.0):
        raise ConfigError(f"{where} late_epoch_s must be within 0..10 s, got {r.late_epoch_s}")
    lo, hi = r.stamp_offset_s
    if not (-0.5 / r.rate_hz < lo <= hi < 0.5 / r.rate_hz):
        raise ConfigError(
            f"{where} stamp_offset_s must be a [min, max] range within +-half an epoch interval, got {[lo, hi]}"
        )
    if not (math.isfinite(r.cn0_resolution_dbhz) and 0.0 <= r.cn0_resolution_dbhz <= 5.0):
        raise ConfigError(
            f"{where} cn0_resolution_dbhz must be within 0..5 dB-Hz, got {r.cn0_resolution_dbhz}"
        )


def builtin_scene_names() -> list[str]:
    """Names of the scenes shipped in ``skyfactor/experiments/simulation/scenes``."""
    root = resources.files(__package__).joinpath("scenes")
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a built-in scene by name (``canyon-regular``) or a scene TOML file by path."""
    text: str
    src: str
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"cannot read scene file {path} ({exc.strerror}); check the path") from exc
        src = str(path)
    else:
        names = builtin_scene_names()
        if str(name_or_path) not in names:
            raise ConfigError(
                f"unknown scene {str(name_or_path)!r}: not a file and not a built-in scene "
                f"(built-ins: {', '.join(names)})"
            )
        res = resources.files(__package__).joinpath("scenes", f"{name_or_path}.toml")
        text = res.read_text(encoding="utf-8")
        src = f"builtin:{name_or_path}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scene {src}: invalid TOML: {exc}") from None
    scene = parse_scene(data, src)
    if scene.gnss.nav and not src.startswith("builtin:"):
        nav = Path(scene.gnss.nav)
        if not nav.is_absolute():
            scene = replace(scene, gnss=replace(scene.gnss, nav=str((path.parent / nav).resolve())))
    return scene
