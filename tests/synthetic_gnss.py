"""The one builder of synthetic measurement tables for the tests (a helper, not a test module).

Tests take the builders as fixtures from ``tests/conftest.py`` (``synthetic_table``, ``sky_table``,
``straight_drive``); only the constants here (``IONO_GPS``, ``P0_LLH``, ``P_RX``, ``GOOD``) are imported.

- :func:`moving_receiver`: a receiver driving east, ~10 satellites of G, C and E, broadcast atmosphere, noise.
- :func:`sky_geometry`: a static receiver, satellites given as (el, az, system) per epoch, exact pseudoranges
  without atmosphere.
- :func:`straight_drive`: a straight drive with exact pseudoranges *and* Doppler, for the sliding window.

All three fill the table through :func:`assemble_table`, so the table layout is written once.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from skyfactor.estimation.records import evaluate_records
from skyfactor.gnss.constants import C_MPS, FREQ_B1I_HZ, FREQ_L1_HZ, OMEGA_E_RADPS
from skyfactor.gnss.epoch import MeasurementTable
from skyfactor.gnss.frames import enu_to_ecef, llh_to_ecef, rot_enu_ecef
from skyfactor.gnss.measurement import geometric_range_m, pseudorange_residual, range_rate_residual

IONO_GPS = np.array(
    [1.1176e-08, 7.4506e-09, -5.9605e-08, -5.9605e-08, 9.0112e04, 9.8304e04, -6.5536e04, -5.2429e05]
)
"""Typical broadcast Klobuchar coefficients (alpha0..3, beta0..3)."""

P0_LLH = np.array([np.deg2rad(22.3), np.deg2rad(114.17), 10.0])
"""Start of :func:`moving_receiver` (lat rad, lon rad, h m)."""

P_RX = llh_to_ecef([np.deg2rad(22.3), np.deg2rad(114.18), 10.0])
"""The static receiver of :func:`sky_geometry` (ECEF m)."""

GOOD = [(90, 0, "G"), (30, 0, "G"), (30, 120, "G"), (30, 240, "G"), (45, 60, "C"), (45, 200, "C")]
"""A well-conditioned six-satellite sky for :func:`sky_geometry`: (el deg, az deg, system)."""

# (system, elevation deg, azimuth deg): a well-spread sky.
SKY: list[tuple[str, float, float]] = [
    ("G", 75, 10), ("G", 40, 80), ("G", 25, 160), ("G", 35, 250), ("G", 20, 320),
    ("C", 60, 200), ("C", 30, 20), ("C", 45, 120),
    ("E", 50, 300), ("E", 22, 230),
]  # fmt: skip

DRIVE_LLH = np.array([np.deg2rad(22.3), np.deg2rad(114.18), 10.0])
"""Start of :func:`straight_drive` (lat rad, lon rad, h m)."""

DRIVE_SATS = [("G01", 70, 10), ("G02", 45, 80), ("G03", 30, 160), ("G04", 55, 230), ("G05", 25, 300),
              ("C01", 60, 120), ("C02", 35, 200), ("C03", 40, 340)]  # fmt: skip
"""The satellites of :func:`straight_drive`: (sat, el deg, az deg)."""


def assemble_table(
    epoch_index: npt.ArrayLike,
    n_epochs: int,
    *,
    sat: Sequence[str],
    pr_m: npt.ArrayLike,
    p_sv_ecef_m: npt.ArrayLike,
    freq_hz: npt.ArrayLike,
    code: npt.ArrayLike,
    week: int,
    tow0_s: float,
    cn0_dbhz: npt.ArrayLike | float = 45.0,
    dop_hz: npt.ArrayLike | None = None,
    v_sv_ecef_mps: npt.ArrayLike | None = None,
    dt_sv_s: npt.ArrayLike | None = None,
    interval_s: float = 1.0,
) -> MeasurementTable:
    """A :class:`MeasurementTable` of ``n_epochs`` epochs every ``interval_s`` (1 Hz) from ``tow0_s``; records in
    epoch order.

    ``epoch_index`` (M,) is the epoch of each record; the system is the first letter of ``sat``. Unset columns
    are what a clean recording gives: no Doppler, satellites at rest, no satellite clock, TGD or ephemeris
    variance, every record usable.
    """
    ep = np.asarray(epoch_index, dtype=np.int64)
    m = ep.shape[0]
    sats = np.array(sat)
    counts = np.bincount(ep, minlength=n_epochs)
    return MeasurementTable(
        week=np.full(n_epochs, week, dtype=np.int64),
        tow_s=tow0_s + interval_s * np.arange(n_epochs, dtype=np.float64),
        flag=np.zeros(n_epochs, dtype=np.int8),
        line=np.arange(n_epochs, dtype=np.int64),
        epoch_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        epoch_index=ep,
        sat=sats,
        system=np.array([s[0] for s in sats], dtype="<U1"),
        code=np.asarray(code),
        freq_hz=np.asarray(freq_hz, dtype=np.float64),
        pr_m=np.asarray(pr_m, dtype=np.float64),
        dop_hz=np.full(m, np.nan) if dop_hz is None else np.asarray(dop_hz, dtype=np.float64),
        cn0_dbhz=np.broadcast_to(np.asarray(cn0_dbhz, dtype=np.float64), (m,)).copy(),
        p_sv_ecef_m=np.asarray(p_sv_ecef_m, dtype=np.float64).reshape(-1, 3),
        v_sv_ecef_mps=np.zeros((m, 3)) if v_sv_ecef_mps is None else np.asarray(v_sv_ecef_mps, np.float64),
        dt_sv_s=np.zeros(m) if dt_sv_s is None else np.asarray(dt_sv_s, dtype=np.float64),
        ddt_sv_sps=np.zeros(m),
        tgd_s=np.zeros(m),
        var_eph_m2=np.zeros(m),
        sv_ok=np.ones(m, dtype=bool),
        sv_reason=np.full(m, "", dtype="<U16"),
    )


@dataclass(frozen=True)
class Synthetic:
    """A synthetic table and the truth it was made from."""

    table: MeasurementTable
    p_true_ecef_m: np.ndarray
    """(E, 3)."""
    clock_true_m: dict[str, np.ndarray]
    """Per system, (E,)."""


def _enu_to_ecef_dir(e: np.ndarray, n: np.ndarray, u: np.ndarray, lat: float, lon: float) -> np.ndarray:
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    x = -so * e - sl * co * n + cl * co * u
    y = co * e - sl * so * n + cl * so * u
    z = cl * n + sl * u
    return np.stack([x, y, z], axis=-1)


def moving_receiver(
    n_epochs: int = 5,
    seed: int = 0,
    noise_m: float = 1.0,
    bias_m: dict[tuple[int, int], float] | None = None,
    sky: list[tuple[str, float, float]] | None = None,
    speed_mps: float = 10.0,
) -> Synthetic:
    """E epochs at 1 Hz of a receiver moving east at ``speed_mps``; ``bias_m[(epoch, sat index)]`` is added.

    The pseudoranges carry the broadcast ionosphere (:data:`IONO_GPS`) and the troposphere model, satellite
    clocks and Gaussian noise of ``noise_m``.
    """
    rng = np.random.default_rng(seed)
    sats: list[tuple[str, float, float]] = list(SKY) if sky is None else sky
    n = len(sats)
    p0 = llh_to_ecef(P0_LLH[None])[0]
    east = _enu_to_ecef_dir(np.array(1.0), np.array(0.0), np.array(0.0), P0_LLH[0], P0_LLH[1])
    clocks = {"G": 1000.0 + 50.0 * np.arange(n_epochs), "C": 1020.0 + 50.0 * np.arange(n_epochs),
              "E": 990.0 + 50.0 * np.arange(n_epochs)}  # fmt: skip
    sys_ = np.array([s for s, _, _ in sats])
    el = np.deg2rad([e for _, e, _ in sats])
    az = np.deg2rad([a for _, _, a in sats])
    u = _enu_to_ecef_dir(np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el), P0_LLH[0], P0_LLH[1])
    sat: list[str] = []
    pr_all, psv_all, dts_all, cn0_all, freq_all = [], [], [], [], []
    p_true = np.zeros((n_epochs, 3))
    tow = 46800.0 + np.arange(n_epochs)
    for e in range(n_epochs):
        p = p0 + east * speed_mps * e
        p_true[e] = p
        psv = p + 2.2e7 * u + rng.normal(0.0, 1e3, (n, 3))  # satellites drift a little
        dts = rng.normal(0.0, 1e-4, n)
        cn0 = rng.uniform(30.0, 48.0, n)
        freq = np.where(sys_ == "C", FREQ_B1I_HZ, FREQ_L1_HZ)
        ev = evaluate_records(
            np.repeat(p[None], n, 0), psv, np.full(n, tow[e]), sys_, freq, cn0, np.zeros(n), iono_gps=IONO_GPS
        )
        b = np.array([clocks[s][e] for s in sys_])
        r0, _ = pseudorange_residual(0.0, p, b, psv, dts, ev.atmos_delay_m)
        pr = -r0 + rng.normal(0.0, noise_m, n)
        for (ee, k), v in (bias_m or {}).items():
            if ee == e:
                pr[k] += v
        sat += [f"{s}{i + 1:02d}" for i, s in enumerate(sys_)]
        pr_all.append(pr)
        psv_all.append(psv)
        dts_all.append(dts)
        cn0_all.append(cn0)
        freq_all.append(freq)
    system = np.array([s[0] for s in sat])
    table = assemble_table(
        np.repeat(np.arange(n_epochs), n),
        n_epochs,
        sat=sat,
        pr_m=np.concatenate(pr_all),
        p_sv_ecef_m=np.concatenate(psv_all),
        freq_hz=np.concatenate(freq_all),
        code=np.where(system == "C", "C2I", "C1C"),
        week=2050,
        tow0_s=46800.0,
        cn0_dbhz=np.concatenate(cn0_all),
        dt_sv_s=np.concatenate(dts_all),
    )
    return Synthetic(table=table, p_true_ecef_m=p_true, clock_true_m=clocks)


def sky_direction_ecef_m(el_deg: npt.ArrayLike, az_deg: npt.ArrayLike, r: float = 2.2e7) -> np.ndarray:
    """Satellite positions (N, 3) ECEF at range ``r`` from :data:`P_RX` in the given directions."""
    el, az = np.deg2rad(el_deg), np.deg2rad(az_deg)
    enu = np.stack([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)], axis=1) * r
    return enu_to_ecef(enu, P_RX)


def sky_geometry(
    epochs: Sequence[Sequence[tuple[float, float, str]]],
    clock_m: tuple[float, float] = (150.0, -40.0),
    noise: npt.ArrayLike | None = None,
    p_rx: np.ndarray = P_RX,
) -> MeasurementTable:
    """A table from lists of (el_deg, az_deg, system) per epoch seen from :data:`P_RX`: exact pseudoranges
    without atmosphere (range + ``clock_m[0]`` for G, ``clock_m[1]`` otherwise, + ``noise``), all on L1 C1C."""
    sats, ep, dirs = [], [], []
    for e, sv in enumerate(epochs):
        for k, (el, az, s) in enumerate(sv):
            sats.append(f"{s}{k + 1:02d}")
            dirs.append((el, az))
            ep.append(e)
    p_sv = sky_direction_ecef_m([d[0] for d in dirs], [d[1] for d in dirs]).reshape(-1, 3)
    system = np.array([s[0] for s in sats], dtype="<U1")
    m = len(sats)
    rho, _ = geometric_range_m(p_rx, p_sv)
    clk = np.where(system == "G", clock_m[0], clock_m[1])
    pr = rho + clk + (0.0 if noise is None else np.asarray(noise))
    return assemble_table(
        ep, len(epochs), sat=sats, pr_m=pr, p_sv_ecef_m=p_sv, freq_hz=np.full(m, 1575.42e6),
        code=np.full(m, "C1C"), week=2061, tow0_s=1000.0,
    )  # fmt: skip


def straight_drive(
    n: int = 40,
    speed_mps: float = 10.0,
    heading_deg: float = 60.0,
    stationary_until: int = 0,
    dop_noise_mps: float = 0.0,
    clock_jump_at: int | None = None,
    empty_epoch: int | None = None,
    seed: int = 1,
    interval_s: float = 1.0,
) -> tuple[MeasurementTable, np.ndarray, np.ndarray]:
    """A straight drive, an epoch every ``interval_s`` (1 Hz; ``stationary_until`` and ``clock_jump_at`` are epoch
    indices), stationary before ``stationary_until``, seen by :data:`DRIVE_SATS`,
    noise-free pseudoranges, Doppler with noise ``dop_noise_mps`` and a receiver clock drift of 60 m/s.

    Returns the table, true positions (n, 3) and true velocities (n, 3), ECEF.
    """
    rng = np.random.default_rng(seed)
    p0 = llh_to_ecef(DRIVE_LLH)
    r_enu = rot_enu_ecef(DRIVE_LLH[0], DRIVE_LLH[1])
    hd = np.deg2rad(heading_deg)
    v_enu = speed_mps * np.array([np.sin(hd), np.cos(hd), 0.0])
    t = interval_s * np.arange(n, dtype=np.float64)
    moving_s = np.clip(t - interval_s * stationary_until, 0.0, None)
    p_true = enu_to_ecef(moving_s[:, None] * v_enu[None, :], p0)
    v_true = np.where((t >= interval_s * stationary_until)[:, None], (r_enu.T @ v_enu)[None, :], 0.0)
    b_true = {"G": 3000.0 + 60.0 * t, "C": 3040.0 + 60.0 * t}
    if clock_jump_at is not None:
        for s in b_true:
            b_true[s] = b_true[s] + np.where(t >= interval_s * clock_jump_at, C_MPS * 1e-3, 0.0)
    drift = 60.0
    rows = []
    for i in range(n):
        if i == empty_epoch:
            continue
        for sat, el_deg, az_deg in DRIVE_SATS:
            el, az = np.deg2rad(el_deg), np.deg2rad(az_deg + 0.01 * i)
            enu = np.array([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)]) * 2.2e7
            p_sv = enu_to_ecef(enu[None, :], p0)[0]
            v_sv = r_enu.T @ np.array([2000.0, -1500.0, 800.0]) * (1 if sat[-1] in "135" else -1)
            rng_m, u = geometric_range_m(p_true[i], p_sv)
            pr = float(rng_m) + b_true[sat[0]][i]
            k = OMEGA_E_RADPS / C_MPS
            vs, vr, x = v_sv, v_true[i], p_true[i]
            rate = float(u @ (vs - vr)) + k * (
                vs[1] * x[0] + p_sv[1] * vr[0] - vs[0] * x[1] - p_sv[0] * vr[1]
            )
            rate += drift + dop_noise_mps * rng.standard_normal()
            f = FREQ_L1_HZ if sat[0] == "G" else FREQ_B1I_HZ
            rows.append((i, sat, pr, -rate * f / C_MPS, f, p_sv, v_sv))
    table = assemble_table(
        [r[0] for r in rows],
        n,
        sat=[r[1] for r in rows],
        pr_m=[r[2] for r in rows],
        p_sv_ecef_m=np.array([r[5] for r in rows]),
        freq_hz=[r[4] for r in rows],
        code=np.array(["C1C" if r[1][0] == "G" else "C2I" for r in rows]),
        week=2051,
        tow0_s=46700.0,
        dop_hz=[r[3] for r in rows],
        v_sv_ecef_mps=np.array([r[6] for r in rows]),
        interval_s=interval_s,
    )
    return table, p_true, v_true


@dataclass(frozen=True)
class ImuDrive:
    """A drive with exact GNSS (pseudoranges, Doppler at the antenna) and the exact IMU of its body."""

    table: MeasurementTable
    p_ant_ecef_m: np.ndarray
    """(E, 3) true antenna positions."""
    v_ant_ecef_mps: np.ndarray
    """(E, 3) true antenna velocities."""
    heading_rad: np.ndarray
    """(E,) true heading of the body's forward axis, clockwise from north."""
    imu_t_s: np.ndarray
    """(N,) IMU stamps, GPS seconds since the GPS epoch (``week * 604800 + tow``)."""
    gyro_radps: np.ndarray
    """(N, 3) angular rate of the body (x right, y forward, z up), earth rate included."""
    accel_mps2: np.ndarray
    """(N, 3) specific force in the body frame (gravity ``gravity_mps2`` and the Coriolis term included)."""


def imu_drive(
    kind: str = "straight",
    n: int = 40,
    speed_mps: float = 10.0,
    accel_mps2: float = 0.2,
    radius_m: float = 60.0,
    lever_m: tuple[float, float, float] = (0.3, 0.6, 1.4),
    gravity_mps2: float = 9.79,
    rate_hz: float = 100.0,
    heading0_deg: float = 30.0,
) -> ImuDrive:
    """A level drive at 1 Hz seen by :data:`DRIVE_SATS`: ``straight`` (speeding up at ``accel_mps2``) or
    ``turn`` (a right turn at ``speed_mps`` on a circle of ``radius_m``). The IMU (body x right, y forward,
    z up) is at the body origin; the antenna at ``lever_m`` in the body frame. The local ENU frame at
    :data:`DRIVE_LLH` is earth-fixed: the gyro reads the earth rate and the accelerometer the Coriolis term."""
    p0 = llh_to_ecef(DRIVE_LLH)
    r_enu = rot_enu_ecef(DRIVE_LLH[0], DRIVE_LLH[1])
    w_ie = OMEGA_E_RADPS * np.array([0.0, np.cos(DRIVE_LLH[0]), np.sin(DRIVE_LLH[0])])
    psi0 = np.deg2rad(heading0_deg)
    lever = np.asarray(lever_m, dtype=np.float64)

    def state(t: np.ndarray) -> tuple[np.ndarray, ...]:
        if kind == "straight":
            psi = np.full_like(t, psi0)
            rate = np.zeros_like(t)
            s = speed_mps * t + 0.5 * accel_mps2 * t * t
            ds, dds = speed_mps + accel_mps2 * t, np.full_like(t, accel_mps2)
            d = np.stack([np.sin(psi), np.cos(psi), 0.0 * t], axis=1)
            return s[:, None] * d, ds[:, None] * d, dds[:, None] * d, psi, rate
        rate = np.full_like(t, speed_mps / radius_m)  # clockwise: a right turn
        psi = psi0 + rate * t
        c = np.array([radius_m * np.cos(psi0), -radius_m * np.sin(psi0), 0.0])  # centre, right of the start
        p = c + radius_m * np.stack([-np.cos(psi), np.sin(psi), 0.0 * t], axis=1)
        v = speed_mps * np.stack([np.sin(psi), np.cos(psi), 0.0 * t], axis=1)
        a = speed_mps * rate[:, None] * np.stack([np.cos(psi), -np.sin(psi), 0.0 * t], axis=1)
        return p, v, a, psi, rate

    def r_enu_body(psi: np.ndarray) -> np.ndarray:  # columns: right, forward, up
        s, c = np.sin(psi), np.cos(psi)
        z, o = np.zeros_like(psi), np.ones_like(psi)
        return np.stack([np.stack([c, -s, z], 1), np.stack([s, c, z], 1), np.stack([z, z, o], 1)], axis=2)

    t_imu = np.arange(0.0, n - 1 + 1e-9, 1.0 / rate_hz)
    p, v, a, psi, rate = state(t_imu)
    rot = r_enu_body(psi)
    w_body = np.einsum("nji,j->ni", rot, w_ie) + np.stack([0 * psi, 0 * psi, -rate], axis=1)
    f_enu = a + 2.0 * np.cross(w_ie, v) + np.array([0.0, 0.0, gravity_mps2])
    f_body = np.einsum("nji,nj->ni", rot, f_enu)
    t_gnss = np.arange(n, dtype=np.float64)
    p, v, _, psi_g, rate_g = state(t_gnss)
    rot_g = r_enu_body(psi_g)
    omega_enu = np.stack([0 * psi_g, 0 * psi_g, -rate_g], axis=1)
    p_ant_enu = p + rot_g @ lever
    v_ant_enu = v + np.cross(omega_enu, rot_g @ lever)
    p_ant = enu_to_ecef(p_ant_enu, p0)
    v_ant = v_ant_enu @ r_enu
    b_true = {"G": 3000.0 + 60.0 * t_gnss, "C": 3040.0 + 60.0 * t_gnss}
    rows = []
    for i in range(n):
        for sat, el_deg, az_deg in DRIVE_SATS:
            el, az = np.deg2rad(el_deg), np.deg2rad(az_deg + 0.01 * i)
            enu = np.array([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)]) * 2.2e7
            p_sv = enu_to_ecef(enu[None, :], p0)[0]
            v_sv = r_enu.T @ np.array([2000.0, -1500.0, 800.0]) * (1 if sat[-1] in "135" else -1)
            r_pr, _ = pseudorange_residual(0.0, p_ant[i], b_true[sat[0]][i], p_sv, 0.0, 0.0)
            r_rr, _ = range_rate_residual(0.0, p_ant[i], v_ant[i], 60.0, p_sv, v_sv, 0.0)
            f = FREQ_L1_HZ if sat[0] == "G" else FREQ_B1I_HZ
            rows.append((i, sat, -float(r_pr), float(r_rr) * f / C_MPS, f, p_sv, v_sv))
    table = assemble_table(
        [r[0] for r in rows], n, sat=[r[1] for r in rows], pr_m=[r[2] for r in rows],
        p_sv_ecef_m=np.array([r[5] for r in rows]), freq_hz=[r[4] for r in rows],
        code=np.array(["C1C" if r[1][0] == "G" else "C2I" for r in rows]), week=2051, tow0_s=46700.0,
        dop_hz=[r[3] for r in rows], v_sv_ecef_mps=np.array([r[6] for r in rows]),
    )  # fmt: skip
    t0 = 2051 * 604800.0 + 46700.0
    return ImuDrive(table, p_ant, v_ant, np.mod(psi_g, 2 * np.pi), t0 + t_imu, w_body, f_body)


def records_subset(table: MeasurementTable, keep: np.ndarray) -> MeasurementTable:
    """``table`` with only the records ``keep`` (M,) bool; every epoch stays (an epoch may become empty)."""
    m = table.sat.shape[0]
    fields = {}
    for name in MeasurementTable.__dataclass_fields__:
        v = getattr(table, name)
        per_epoch = name in ("week", "tow_s", "flag", "line", "epoch_start")
        fields[name] = v[keep] if isinstance(v, np.ndarray) and not per_epoch and v.shape[:1] == (m,) else v
    counts = np.bincount(table.epoch_index[keep], minlength=table.n_epochs)
    fields["epoch_start"] = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return MeasurementTable(**fields)


MakeSynthetic = Callable[..., Synthetic]
"""The type of the ``synthetic_table`` fixture (:func:`moving_receiver`)."""
MakeSkyTable = Callable[..., MeasurementTable]
"""The type of the ``sky_table`` fixture (:func:`sky_geometry`)."""
MakeDrive = Callable[..., tuple[MeasurementTable, np.ndarray, np.ndarray]]
"""The type of the ``straight_drive`` fixture (:func:`straight_drive`)."""
MakeImuDrive = Callable[..., ImuDrive]
"""The type of the ``imu_drive`` fixture (:func:`imu_drive`)."""
