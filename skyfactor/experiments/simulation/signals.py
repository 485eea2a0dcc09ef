"""GNSS signal propagation in the canyon and the receiver's observables.

Per satellite and epoch:

- **LOS** when the direct ray from the antenna towards the satellite is clear of buildings and buses;
- else **NLOS** when a facade reflects it specularly (image method, plane wave from direction ``u``): the
  receiver sees the reflection along ``u_r = u - 2 (u . n) n``; the reflection point
  ``q = p + s u_r`` with ``s = d / (u . n)`` (``d`` the antenna's distance to the facade plane) must lie on
  the facade, the leg receiver -> q must reach the facade unobstructed and the leg q -> satellite must be
  clear. The excess path is ``2 d (u . n) = 2 d cos(el) cos(psi)`` (``psi`` the azimuth between the
  satellite and the facade normal). Of several valid reflections the shortest is received.
- **blocked** otherwise (not received), or when the received power is below the tracking threshold.

Pseudorange (the estimators' forward model, :func:`skyfactor.gnss.measurement.pseudorange_model_m`)::

    P = |p_sv(t_tx) - p_rx(t)| + omega_e (x_sv y_rx - y_sv x_rx) / c + c (dt_rx + isb_sys - dt_sv(t_tx))
        + c tgd + I + T + e_sis + extra + multipath + noise

with ``t = t_tag - dt_rx`` the true reception time, ``t_tx = t - tau``, ``I`` the true ionosphere, ``T`` the
true troposphere and ``e_sis`` the broadcast orbit and clock error of :mod:`.budget` (each differs from the
receiver's model by the scene's ``[errors]``; with a switch off the term is the receiver's own model:
Klobuchar with the nav file's coefficients scaled by ``(f_L1 / f)^2``, Saastamoinen at ``[gnss] humidity``, no
SISRE). A direct ray blocked just below a roof edge may arrive diffracted over it (knife edge, class NLOS,
``extra`` its extra length, reflector ``edge:<facade>``); a direct ray grazing an edge is attenuated.

Doppler ``D = -(d rho / dt + c (ddt_rx - ddt_sv) + d extra / dt + d e_sis / dt) f / c`` (``d rho / dt - c
ddt_sv``: the forward model :func:`skyfactor.gnss.measurement.range_rate_model_mps`) with ``d extra / dt = 2
(v_rx . n)(u . n) + 2 d (du/dt . n)``.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...gnss.atmosphere import iono_scale_to, saastamoinen_delay_m
from ...gnss.constants import C_MPS, FREQ_B1I_HZ, FREQ_L1_HZ
from ...gnss.ephemeris import satellite_states
from ...gnss.frames import ecef_to_llh, rot_enu_ecef
from ...gnss.measurement import geometric_range_m, pseudorange_model_m, range_rate_model_mps
from ...gnss.navdata import NavData
from .budget import IonosphereTruth, SisreModel, knife_edge_loss_db, tropo_truth_m
from .scene import ErrorBudget, GnssSettings
from .world import MATERIALS, World

__all__ = [
    "CODES",
    "EpochSignals",
    "Observation",
    "ReceiverClock",
    "ReceiverErrors",
    "Reflections",
    "SignalClass",
    "SignalModel",
    "carrier_hz",
    "code_multipath_error_m",
    "double_reflections",
    "specular_reflections",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

CODES: dict[str, tuple[str, str, str]] = {
    "G": ("C1C", "D1C", "S1C"),
    "E": ("C1C", "D1C", "S1C"),
    "C": ("C2I", "D2I", "S2I"),
}
"""RINEX codes (pseudorange, Doppler, C/N0) written per constellation."""


def carrier_hz(sats: npt.NDArray[np.str_]) -> FloatArray:
    """Carrier frequency of the simulated signal of each satellite (L1/E1, BeiDou B1I) [Hz]."""
    sys = np.asarray(sats).astype("<U1")
    return np.where(sys == "C", FREQ_B1I_HZ, FREQ_L1_HZ)


CHIP_CA_M = C_MPS / 1.023e6
"""Chip length of GPS C/A and Galileo E1 [m]."""
CHIP_B1I_M = C_MPS / 2.046e6
"""Chip length of BeiDou B1I [m]."""


def code_multipath_error_m(
    alpha: npt.ArrayLike,
    delay_m: npt.ArrayLike,
    lam_m: npt.ArrayLike,
    chip_m: npt.ArrayLike,
    spacing_chips: float,
) -> FloatArray:
    """Code tracking error of a direct signal plus one reflection of relative amplitude ``alpha`` and excess
    path ``delay_m`` for an early-late DLL of spacing ``d`` chips (Van Dierendonck et al. 1992; the envelope of
    Braasch 1996, in Parkinson and Spilker, GPS: Theory and Applications I, ch. 14)::

        e = alpha cos(theta) / (1 + alpha cos(theta)) * min(delay, d T_c / 2),   theta = 2 pi delay / lambda

    for ``delay < T_c (1 + d / 2)``, 0 beyond; ``theta`` the carrier phase of the reflection relative to the
    direct signal, which turns quickly while the car moves and stays while it stands. ``alpha`` is capped at
    0.7 (against a reflection nearly as strong as the direct signal the loop does not hold lock).
    """
    a = np.minimum(np.asarray(alpha, dtype=np.float64), 0.7)  # a stronger reflection beside it: no lock
    dly = np.asarray(delay_m, dtype=np.float64)
    chip = np.asarray(chip_m, dtype=np.float64)
    c = a * np.cos(2 * math.pi * dly / np.asarray(lam_m, dtype=np.float64))
    env = np.minimum(dly, spacing_chips * chip / 2.0)
    return np.asarray(np.where(dly < chip * (1.0 + spacing_chips / 2.0), c / (1.0 + c) * env, 0.0))


class SignalClass(enum.IntEnum):
    """Propagation class of a signal (``signals.csv`` writes the lower-case name)."""

    LOS = 0
    NLOS = 1
    BLOCKED = 2


@dataclass(frozen=True)
class EpochSignals:
    """Noise-free propagation of S satellites at one instant (structure of arrays)."""

    sat: npt.NDArray[np.str_]
    """(S,) satellite ids (those above the horizon with an ephemeris)."""
    cls: IntArray
    """(S,) :class:`SignalClass` of the propagation (before the C/N0 threshold)."""
    nlos_excess_m: FloatArray
    """(S,) excess path of the received path [m] (0 for LOS and blocked)."""
    nlos_excess_rate_mps: FloatArray
    """(S,) time derivative of ``nlos_excess_m`` [m/s]."""
    facade: IntArray
    """(S,) reflecting facade index or -1 (of a two-bounce path: the last bounce, seen from the antenna)."""
    first_facade: IntArray
    """(S,) first bounce of a two-bounce path (-1 for a single reflection, LOS or blocked)."""
    loss_db: FloatArray
    """(S,) reflection loss of the received NLOS path [dB] (0 for LOS)."""
    foliage: BoolArray
    """(S,) the received path crosses a tree canopy."""
    el_rad: FloatArray
    """(S,) elevation [rad]."""
    az_rad: FloatArray
    """(S,) azimuth [rad], clockwise from north."""
    range_m: FloatArray
    """(S,) noise-free pseudorange without receiver clock [m]: range with Sagnac - c dt_sv + c tgd + I + T
    + extra."""
    rate_mps: FloatArray
    """(S,) the carrier's range rate [m/s] (range rate with Sagnac, - c ddt_sv, + extra and SISRE rates, minus
    the ionosphere's rate: the time derivative of ``range_m - 2 iono_m``)."""
    iono_m: FloatArray
    """(S,) true ionospheric delay [m]."""
    tropo_m: FloatArray
    """(S,) true tropospheric delay [m]."""
    iono_resid_m: FloatArray
    """(S,) true ionosphere minus the receiver's Klobuchar [m]."""
    tropo_resid_m: FloatArray
    """(S,) true troposphere minus the receiver's standard-atmosphere Saastamoinen (humidity 0.7) [m]."""
    eph_m: FloatArray
    """(S,) broadcast orbit and clock error along the line of sight (SISRE) [m]."""
    diffracted: BoolArray
    """(S,) the received path is diffracted over a roof edge (``facade`` the edge's facade)."""
    diffraction_m: FloatArray
    """(S,) extra length of the diffracted path [m] (0 unless diffracted)."""
    edge_loss_db: FloatArray
    """(S,) knife-edge loss of a diffracted path or of a LOS ray grazing an edge [dB]."""
    los_multipath_m: FloatArray
    """(S,) code tracking error of a LOS signal from a facade reflection received beside it [m] (0 for NLOS,
    blocked, or without a valid reflection; :func:`code_multipath_error_m`)."""


@dataclass
class ReceiverClock:
    """Receiver clock: bias and drift random walks (GPST), plus inter-system biases [s]."""

    bias_s: float
    drift_sps: float
    isb_s: dict[str, float]

    def offset_s(self, system: str) -> float:
        """Clock offset of a constellation's measurements [s]."""
        return self.bias_s + self.isb_s.get(system, 0.0)


class SignalModel:
    """Ray tracing of the satellites' signals from one antenna position, against a :class:`World`."""

    def __init__(
        self,
        world: World,
        nav: NavData,
        sats: npt.NDArray[np.str_],
        settings: GnssSettings,
        origin_ecef_m: FloatArray,
        rng: np.random.Generator | None = None,
        errors: ErrorBudget | None = None,
        errors_rng: np.random.Generator | None = None,
        t0_tow_s: float = 0.0,
    ) -> None:
        """``errors`` None switches every error source of :class:`ErrorBudget` off (the receiver's models are
        the truth); ``errors_rng`` draws its random parts; ``t0_tow_s`` starts the tropospheric wet walk."""
        self.world = world
        self.nav = nav
        self.sats = np.asarray(sats, dtype="<U3")
        self.settings = settings
        self.origin_ecef_m = np.asarray(origin_ecef_m, dtype=np.float64)
        llh = ecef_to_llh(self.origin_ecef_m)
        self.r_enu_ecef = rot_enu_ecef(float(llh[0]), float(llh[1]))
        self.iono8 = np.concatenate([settings.iono_alpha, settings.iono_beta])
        self.mask_rad = math.radians(settings.elevation_mask_deg)
        self.sat_index = {str(x): i for i, x in enumerate(self.sats)}
        loss_by_mat = np.array([settings.reflection_loss_db.get(m, 8.0) for m in MATERIALS])
        fac = world.facades
        r = np.random.default_rng(0) if rng is None else rng
        self.pair_loss_db = loss_by_mat[fac.material][
            None, :
        ] + settings.reflection_pair_sigma_db * r.standard_normal((self.sats.shape[0], fac.count))
        """(S_all, F) power loss of a reflection of each satellite's signal off each facade [dB]: the material's
        mean loss plus a fixed random part (roughness, incidence); the receiver tracks the strongest path."""
        off = ErrorBudget(
            iono=False, tropo=False, ephemeris=False, multipath=False, nlos_tracking=False, facade_multipath=False,
            diffraction=False, calibration=False,
        )  # fmt: skip
        self.errors = off if errors is None else errors
        er = np.random.default_rng(1) if errors_rng is None else errors_rng
        self.iono_truth = IonosphereTruth(self.iono8, self.errors, er)
        self.sisre = SisreModel(self.sats, self.errors, er)
        step_s, n_steps = 30.0, 3000
        walk = (
            self.errors.tropo_wet_walk_m_per_sqrt_h * math.sqrt(step_s / 3600.0) * er.standard_normal(n_steps)
        )
        self.wet_grid_tow_s = t0_tow_s - 3600.0 + step_s * np.arange(n_steps)
        self.wet_offset_m = np.cumsum(walk) - np.cumsum(walk)[int(3600.0 / step_s)]
        """Random walk of the true zenith wet delay on a 30 s grid from an hour before ``t0_tow_s`` [m]."""

    def enu_to_ecef(self, p_enu_m: FloatArray) -> FloatArray:
        """ECEF of local ENU points [m]."""
        return np.asarray(np.asarray(p_enu_m) @ self.r_enu_ecef + self.origin_ecef_m)

    def evaluate(
        self,
        week: int,
        t_true_tow_s: float,
        p_enu_m: FloatArray,
        v_enu_mps: FloatArray,
        t_rel_s: float | None,
    ) -> EpochSignals:
        """Propagation and noise-free observables at true reception time ``t_true_tow_s`` (GPST).

        ``p_enu_m``/``v_enu_mps`` (3,) the antenna; ``t_rel_s`` places the buses (None: no buses).
        """
        p_rx = self.enu_to_ecef(p_enu_m)
        v_rx = np.asarray(v_enu_mps) @ self.r_enu_ecef
        sats = self.sats
        tau = np.full(sats.shape[0], 0.075)
        for _ in range(3):
            st = satellite_states(
                self.nav, sats, week, t_true_tow_s - tau, t_sel_tow_s=np.full(sats.shape[0], t_true_tow_s)
            )
            rng_m, _ = geometric_range_m(p_rx, st.p_sv_ecef_m)
            tau = np.where(np.isfinite(rng_m), rng_m / C_MPS, 0.075)
        ok = st.ok & np.isfinite(rng_m)
        d_ecef = st.p_sv_ecef_m - p_rx
        u_ecef = d_ecef / np.linalg.norm(d_ecef, axis=1, keepdims=True)
        u = u_ecef @ self.r_enu_ecef.T
        el = np.arcsin(np.clip(u[:, 2], -1.0, 1.0))
        keep = ok & (el > 0.0)
        sats, u, el, st_p, st_v = sats[keep], u[keep], el[keep], st.p_sv_ecef_m[keep], st.v_sv_ecef_mps[keep]
        dt_sv, ddt_sv, tgd = st.dt_sv_s[keep], st.ddt_sv_sps[keep], st.tgd_s[keep]
        az = np.mod(np.arctan2(u[:, 0], u[:, 1]), 2 * math.pi)
        rho, _ = geometric_range_m(p_rx, st_p)
        # the estimators' forward models, without the receiver clock (added by the receiver) and, for the
        # pseudorange, without group delay, atmosphere and excess path (added below, in this order)
        pr_geo_clk_m, _ = pseudorange_model_m(p_rx, 0.0, st_p, dt_sv, 0.0)
        rate_mps, _, _ = range_rate_model_mps(p_rx, v_rx, 0.0, st_p, st_v, ddt_sv)
        n = sats.shape[0]
        cls = np.full(n, int(SignalClass.BLOCKED), dtype=np.int64)
        extra = np.zeros(n)
        extra_rate = np.zeros(n)
        facade = np.full(n, -1, dtype=np.int64)
        loss_db = np.zeros(n)
        second = np.full(n, -1, dtype=np.int64)
        foliage = np.zeros(n, dtype=bool)
        above = el >= self.mask_rad
        # ---- direct rays
        p = np.asarray(p_enu_m, dtype=np.float64)
        direct = self.world.cast(p, u, t_rel_s, "hard")
        los = above & ~np.isfinite(direct.t_m)
        cls[los] = int(SignalClass.LOS)
        # ---- specular reflections for the others
        cand = np.flatnonzero(above & ~los)
        fac = self.world.facades
        if cand.size and fac.count:
            gsat = np.array([self.sat_index[str(x)] for x in sats[cand]], dtype=np.int64)
            ref = specular_reflections(
                self.world,
                p,
                u[cand],
                t_rel_s,
                self.settings.max_reflection_distance_m,
                self.pair_loss_db[gsat],
                self.settings.path_loss_db_per_m,
            )
            got = ref.facade >= 0
            sel = cand[got]
            cls[sel] = int(SignalClass.NLOS)
            extra[sel] = ref.extra_m[got]
            facade[sel] = ref.facade[got]
            loss_db[sel] = ref.loss_db[got]
            foliage[sel] = ref.foliage[got]
            if self.settings.double_bounce and np.any(~got):
                rest = np.flatnonzero(~got)
                dbl = double_reflections(
                    self.world,
                    p,
                    u[cand[rest]],
                    t_rel_s,
                    self.settings.max_reflection_distance_m,
                    self.pair_loss_db[gsat[rest]],
                )
                g2 = dbl.facade_a >= 0
                sel2 = cand[rest[g2]]
                cls[sel2] = int(SignalClass.NLOS)
                facade[sel2] = dbl.facade_a[g2]
                second[sel2] = dbl.facade_b[g2]
                loss_db[sel2] = dbl.loss_db[g2]
            nl = np.flatnonzero(cls == int(SignalClass.NLOS))
            if nl.size:
                # extra = (p - p_img) . u with p_img the antenna mirrored by the reflectors (last one first);
                # d extra / dt = (v - L v) . u + (p - p_img) . du/dt, du/dt = (v_rel - (v_rel . u) u) / rho
                v_enu = np.asarray(v_enu_mps, dtype=np.float64)
                p_img = np.tile(p, (nl.size, 1))
                v_img = np.tile(v_enu, (nl.size, 1))
                for f_idx in (facade[nl], second[nl]):
                    m = f_idx >= 0
                    nn = fac.normal[np.maximum(f_idx, 0)]
                    dist = np.sum((p_img - fac.p0_m[np.maximum(f_idx, 0)]) * nn, axis=1)
                    p_img = np.where(m[:, None], p_img - 2.0 * dist[:, None] * nn, p_img)
                    v_img = np.where(
                        m[:, None], v_img - 2.0 * np.sum(v_img * nn, axis=1, keepdims=True) * nn, v_img
                    )
                ue = u[nl]
                v_rel = (st_v[nl] - v_rx) @ self.r_enu_ecef.T
                du = (v_rel - np.sum(v_rel * ue, axis=1, keepdims=True) * ue) / rho[nl, None]
                extra[nl] = np.sum((p - p_img) * ue, axis=1)
                extra_rate[nl] = np.sum((v_enu - v_img) * ue, axis=1) + np.sum((p - p_img) * du, axis=1)
        if np.any(los):
            soft = self.world.cast(p, u[los], None, "soft")
            foliage[los] = np.isfinite(soft.t_m)
        # ---- facade reflections beside a LOS signal: code multipath of the composite (see los_multipath_m)
        los_mp = np.zeros(n)
        if self.errors.facade_multipath and fac.count and np.any(los):
            li = np.flatnonzero(los)
            gsat = np.array([self.sat_index[str(x)] for x in sats[li]], dtype=np.int64)
            ref = specular_reflections(
                self.world,
                p,
                u[li],
                t_rel_s,
                self.settings.max_reflection_distance_m,
                self.pair_loss_db[gsat],
                self.settings.path_loss_db_per_m,
            )
            got = ref.facade >= 0
            if np.any(got):
                k = li[got]
                los_mp[k] = code_multipath_error_m(
                    10.0 ** (-(ref.loss_db[got] + self.errors.multipath_antenna_rejection_db) / 20.0),
                    ref.extra_m[got],
                    C_MPS / carrier_hz(sats[k]),
                    np.where(sats[k].astype("<U1") == "C", CHIP_B1I_M, CHIP_CA_M),
                    self.errors.correlator_spacing_chips,
                )
        # ---- knife-edge diffraction at roof edges
        diffracted = np.zeros(n, dtype=bool)
        diff_m = np.zeros(n)
        edge_loss = np.zeros(n)
        if self.errors.diffraction and fac.count:
            lam_m = C_MPS / carrier_hz(sats)
            blocked_b = np.flatnonzero(above & ~los & (direct.facade >= 0))
            if blocked_b.size:
                nu, d1, delta, edge = self._edge(
                    p, u[blocked_b], el[blocked_b], direct.facade[blocked_b], lam_m[blocked_b]
                )
                j = knife_edge_loss_db(nu)
                ok = (delta > 0.0) & (j < self.errors.diffraction_max_loss_db)
                if np.any(ok):
                    leg = self.world.cast(edge[ok], u[blocked_b[ok]], t_rel_s, "hard")
                    ok[ok] = ~np.isfinite(leg.t_m)
                cur = blocked_b
                better = ok & ((cls[cur] != int(SignalClass.NLOS)) | (j < loss_db[cur]))
                sel = cur[better]
                if sel.size:
                    cls[sel] = int(SignalClass.NLOS)
                    diffracted[sel] = True
                    diff_m[sel] = d1[better] * (1.0 - np.cos(delta[better]))
                    extra[sel] = diff_m[sel]
                    # rate of d1 (1 - cos delta) as the antenna moves and the satellite's direction turns
                    v_e = np.asarray(v_enu_mps, dtype=np.float64)
                    v_rel = (st_v[sel] - v_rx) @ self.r_enu_ecef.T
                    du = (v_rel - np.sum(v_rel * u[sel], axis=1, keepdims=True) * u[sel]) / rho[sel, None]
                    hh = 0.05
                    u2 = u[sel] + hh * du
                    u2 /= np.linalg.norm(u2, axis=1, keepdims=True)
                    el2 = np.arcsin(np.clip(u2[:, 2], -1.0, 1.0))
                    _, d1b, deltab, _ = self._edge(p + hh * v_e, u2, el2, direct.facade[sel], lam_m[sel])
                    extra_rate[sel] = (d1b * (1.0 - np.cos(deltab)) - diff_m[sel]) / hh
                    facade[sel] = direct.facade[sel]
                    second[sel] = -1
                    loss_db[sel] = j[better]
                    edge_loss[sel] = j[better]
                    foliage[sel] = False
            los_i = np.flatnonzero(los)
            if los_i.size:
                # the edge under a LOS ray: cast 5 deg lower and take the roof of the facade hit
                el_low = el[los_i] - math.radians(5.0)
                az_l = az[los_i]
                u_low = np.column_stack(
                    [np.cos(el_low) * np.sin(az_l), np.cos(el_low) * np.cos(az_l), np.sin(el_low)]
                )
                low = self.world.cast(p, u_low, t_rel_s, "hard")
                hit = np.flatnonzero(np.isfinite(low.t_m) & (low.facade >= 0))
                if hit.size:
                    nu, _, delta, _ = self._edge(
                        p, u[los_i[hit]], el[los_i[hit]], low.facade[hit], lam_m[los_i[hit]]
                    )
                    edge_loss[los_i[hit]] = np.where(delta < 0.0, knife_edge_loss_db(nu), 0.0)
        # ---- atmosphere, broadcast ephemeris error and the noise-free pseudorange
        llh = ecef_to_llh(p_rx)
        lat, lon = float(llh[0]), float(llh[1])
        scale = iono_scale_to(carrier_hz(sats))
        iono_l1, iono_kb_l1 = self.iono_truth.delays_l1_m(lat, lon, el, az, t_true_tow_s)
        iono, iono_rx = iono_l1 * scale, iono_kb_l1 * scale
        # the carrier phase advances by what the code is delayed: Doppler sees -dI/dt (code-carrier divergence)
        v_rel_all = (st_v - v_rx) @ self.r_enu_ecef.T
        du_all = (v_rel_all - np.sum(v_rel_all * u, axis=1, keepdims=True) * u) / rho[:, None]
        h_s = 0.5
        u_next = u + h_s * du_all
        el_next = np.arcsin(np.clip(u_next[:, 2] / np.linalg.norm(u_next, axis=1), -1.0, 1.0))
        az_next = np.mod(np.arctan2(u_next[:, 0], u_next[:, 1]), 2 * math.pi)
        iono_next, _ = self.iono_truth.delays_l1_m(lat, lon, el_next, az_next, t_true_tow_s + h_s)
        iono_rate = (iono_next - iono_l1) * scale / h_s
        tropo_rx = saastamoinen_delay_m(lat, float(llh[2]), el, 0.7)
        if self.errors.tropo:
            wet = float(np.interp(t_true_tow_s, self.wet_grid_tow_s, self.wet_offset_m))
            tropo = tropo_truth_m(lat, float(llh[2]), el, self.errors, wet)
        else:
            tropo = saastamoinen_delay_m(lat, float(llh[2]), el, self.settings.humidity)
        eph, eph_rate = self.sisre.error_m(sats, t_true_tow_s)
        tgd = np.nan_to_num(tgd)
        range_m = pr_geo_clk_m + C_MPS * tgd + iono + tropo + eph + extra
        return EpochSignals(
            sat=sats,
            cls=cls,
            nlos_excess_m=extra,
            nlos_excess_rate_mps=extra_rate,
            facade=facade,
            first_facade=second,
            loss_db=loss_db,
            foliage=foliage,
            el_rad=el,
            az_rad=az,
            range_m=range_m,
            rate_mps=rate_mps + extra_rate + eph_rate - iono_rate,
            iono_m=iono,
            tropo_m=tropo,
            iono_resid_m=iono - iono_rx,
            tropo_resid_m=tropo - tropo_rx,
            eph_m=eph,
            diffracted=diffracted,
            diffraction_m=diff_m,
            edge_loss_db=edge_loss,
            los_multipath_m=los_mp,
        )

    def _edge(
        self,
        p_enu_m: FloatArray,
        u: FloatArray,
        el_rad: FloatArray,
        facade: IntArray,
        lam_m: FloatArray,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Knife edge at the roof of ``facade`` in the vertical plane of the satellite's azimuth (the facade
        plane met at the horizontal distance ``d_h = d_perp / (-u_h . n)``).

        Returns the Fresnel-Kirchhoff parameter ``nu = 2 sin(delta / 2) sqrt(2 d1 / lambda)`` (plane wave,
        ``d2 -> inf``), the antenna-to-edge distance ``d1``, the edge's elevation minus the ray's ``delta``
        (> 0: the edge hides the satellite) and the edge point (ENU, 5 cm above the roof).
        """
        fac = self.world.facades
        horiz = u[:, :2] / np.maximum(np.linalg.norm(u[:, :2], axis=1, keepdims=True), 1e-12)
        d_perp = np.sum((p_enu_m - fac.p0_m[facade]) * fac.normal[facade], axis=1)
        d_h = np.maximum(d_perp, 0.0) / np.maximum(-np.sum(horiz * fac.normal[facade][:, :2], axis=1), 1e-3)
        dz = fac.height_m[facade] - p_enu_m[2]
        d1 = np.hypot(d_h, dz)
        delta = np.arctan2(dz, d_h) - el_rad
        nu = 2.0 * np.sin(delta / 2.0) * np.sqrt(2.0 * d1 / lam_m)
        edge = np.column_stack(
            [p_enu_m[0] + d_h * horiz[:, 0], p_enu_m[1] + d_h * horiz[:, 1], dz + p_enu_m[2] + 0.05]
        )
        return nu, d1, delta, edge


@dataclass(frozen=True)
class Reflections:
    """The received specular reflection of each of C directions (``facade = -1``: none valid)."""

    facade: IntArray
    """(C,) reflecting facade index, -1 for none."""
    extra_m: FloatArray
    """(C,) excess path ``2 d (u . n)`` [m] (0 for none)."""
    loss_db: FloatArray
    """(C,) reflection loss of the chosen path [dB]."""
    point_m: FloatArray
    """(C, 3) reflection point, ENU [m] (NaN for none)."""
    foliage: BoolArray
    """(C,) a leg of the chosen path crosses a tree canopy."""


def specular_reflections(
    world: World,
    p_enu_m: FloatArray,
    u_enu: FloatArray,
    t_rel_s: float | None,
    max_distance_m: float,
    pair_loss_db: FloatArray | None = None,
    path_loss_db_per_m: float = 0.0,
) -> Reflections:
    """Valid single specular reflections (image method) of plane waves from directions ``u_enu`` (C, 3).

    A facade with outward normal ``n`` reflects direction ``u`` when ``u . n > 0`` and the antenna is in front
    of it (distance ``d > 0``); the reflection point ``q = p + s u_r``, ``u_r = u - 2 (u . n) n``,
    ``s = d / (u . n)`` must lie on the facade, nothing may cut the leg antenna -> q, and the leg q -> sky
    along ``u`` must be clear. Of several valid reflections the one of least loss is kept
    (``pair_loss_db`` (C, F) + ``path_loss_db_per_m`` * excess; ties: shortest excess).
    """
    fac = world.facades
    c_n = u_enu.shape[0]
    facade = np.full(c_n, -1, dtype=np.int64)
    extra = np.zeros(c_n)
    loss_out = np.zeros(c_n)
    point = np.full((c_n, 3), np.nan)
    foliage = np.zeros(c_n, dtype=bool)
    if c_n == 0 or fac.count == 0:
        return Reflections(facade, extra, loss_out, point, foliage)
    p = np.asarray(p_enu_m, dtype=np.float64)
    un = u_enu @ fac.normal.T  # (C, F)
    d = np.sum((p - fac.p0_m) * fac.normal, axis=1)  # (F,)
    valid = (un > 1e-3) & (d[None, :] > 0.05) & (d[None, :] < max_distance_m)
    ci, fi = np.nonzero(valid)
    if ci.size:
        uc = u_enu[ci]
        nf = fac.normal[fi]
        unv = un[ci, fi]
        ur = uc - 2.0 * unv[:, None] * nf
        s_len = d[fi] / unv
        q = p + s_len[:, None] * ur
        along = np.sum((q - fac.p0_m[fi]) * fac.tangent[fi], axis=1)
        on = (
            (along > 0.05)
            & (along < fac.length_m[fi] - 0.05)
            & (q[:, 2] > 0.05)
            & (q[:, 2] < fac.height_m[fi] - 0.05)
        )
        ci, fi, ur, s_len, q, unv, uc, nf = ci[on], fi[on], ur[on], s_len[on], q[on], unv[on], uc[on], nf[on]
    if ci.size:
        leg2 = world.cast(p, ur, t_rel_s, "hard")
        leg1 = world.cast(q + 0.02 * nf, uc, t_rel_s, "hard")
        good = (leg2.t_m >= s_len - 0.05) & ~np.isfinite(leg1.t_m)
        ci, fi, ur, s_len, q, unv, uc = (
            ci[good],
            fi[good],
            ur[good],
            s_len[good],
            q[good],
            unv[good],
            uc[good],
        )
    if ci.size:
        ex = 2.0 * d[fi] * unv
        base = pair_loss_db[ci, fi] if pair_loss_db is not None else np.zeros(ci.shape[0])
        loss = base + path_loss_db_per_m * ex
        order = np.lexsort((ex, loss, ci))
        first = order[np.r_[True, ci[order][1:] != ci[order][:-1]]]
        rows = ci[first]
        facade[rows] = fi[first]
        extra[rows] = ex[first]
        loss_out[rows] = loss[first]
        point[rows] = q[first]
        soft2 = world.cast(p, ur[first], None, "soft")
        soft1 = world.cast(q[first], uc[first], None, "soft")
        foliage[rows] = (soft2.t_m < s_len[first]) | np.isfinite(soft1.t_m)
    return Reflections(facade, extra, loss_out, point, foliage)


@dataclass(frozen=True)
class DoubleReflections:
    """The best two-bounce path (sky -> facade B -> facade A -> antenna) of each of C directions."""

    facade_a: IntArray
    """(C,) facade seen from the antenna (last bounce), -1 for none."""
    facade_b: IntArray
    """(C,) first bounce, -1 for none."""
    extra_m: FloatArray
    """(C,) excess path [m]."""
    loss_db: FloatArray
    """(C,) total reflection loss [dB]."""


def double_reflections(
    world: World,
    p_enu_m: FloatArray,
    u_enu: FloatArray,
    t_rel_s: float | None,
    max_distance_m: float,
    pair_loss_db: FloatArray | None = None,
) -> DoubleReflections:
    """Valid two-bounce specular paths between facades facing each other (backward ray trace).

    The antenna looks along ``b1 = M_A M_B u`` (``M`` the mirror of a facade): the ray must hit facade A
    first, continue along ``M_B u`` to hit facade B, and leave B towards the sky along ``u`` unobstructed.
    The excess path is ``(p - p_img) . u`` with ``p_img = M_B(M_A(p))`` the twice-mirrored antenna.
    """
    fac = world.facades
    c_n = u_enu.shape[0]
    fa = np.full(c_n, -1, dtype=np.int64)
    fb = np.full(c_n, -1, dtype=np.int64)
    extra = np.zeros(c_n)
    loss_out = np.zeros(c_n)
    empty = DoubleReflections(fa, fb, extra, loss_out)
    if c_n == 0 or fac.count < 2:
        return empty
    p = np.asarray(p_enu_m, dtype=np.float64)
    d = np.sum((p - fac.p0_m) * fac.normal, axis=1)
    near = np.flatnonzero(
        (d > -max_distance_m) & (np.linalg.norm(fac.p0_m[:, :2] - p[:2], axis=1) < 2 * max_distance_m)
    )
    un = u_enu @ fac.normal[near].T  # (C, Fn)
    opp = fac.normal[near] @ fac.normal[near].T < -0.5  # (Fn, Fn) facing each other
    ri, bi = np.nonzero(un > 1e-3)  # B faces the satellite
    if ri.size == 0:
        return empty
    counts = opp[bi].sum(axis=1)
    r_arr = np.repeat(ri, counts)
    b_arr = near[np.repeat(bi, counts)]
    a_arr = near[np.nonzero(opp[bi])[1]]
    a_ok = d[a_arr] > 0.05
    r_arr, a_arr, b_arr = r_arr[a_ok], a_arr[a_ok], b_arr[a_ok]
    if r_arr.size == 0:
        return empty
    u = u_enu[r_arr]
    nb, na = fac.normal[b_arr], fac.normal[a_arr]
    b2 = u - 2.0 * np.sum(u * nb, axis=1, keepdims=True) * nb  # M_B u
    b1 = b2 - 2.0 * np.sum(b2 * na, axis=1, keepdims=True) * na  # M_A M_B u
    ok = np.sum(b1 * na, axis=1) < -1e-3
    r_arr, a_arr, b_arr, u, nb, na, b1, b2 = (
        r_arr[ok],
        a_arr[ok],
        b_arr[ok],
        u[ok],
        nb[ok],
        na[ok],
        b1[ok],
        b2[ok],
    )
    if r_arr.size == 0:
        return empty
    h1 = world.cast(p, b1, t_rel_s, "hard")
    ok = np.isfinite(h1.t_m) & (h1.facade == a_arr)
    qa = p + b1 * np.where(ok, h1.t_m, 0.0)[:, None]
    h2 = world.cast(qa + 0.02 * na, b2, t_rel_s, "hard")
    ok &= np.isfinite(h2.t_m) & (h2.facade == b_arr)
    qb = qa + b2 * np.where(ok, h2.t_m, 0.0)[:, None]
    h3 = world.cast(qb + 0.02 * nb, u, t_rel_s, "hard")
    ok &= ~np.isfinite(h3.t_m)
    if not np.any(ok):
        return empty
    r_arr, a_arr, b_arr, u = r_arr[ok], a_arr[ok], b_arr[ok], u[ok]
    na, nb = fac.normal[a_arr], fac.normal[b_arr]
    p_a = p - 2.0 * np.sum((p - fac.p0_m[a_arr]) * na, axis=1, keepdims=True) * na
    p_img = p_a - 2.0 * np.sum((p_a - fac.p0_m[b_arr]) * nb, axis=1, keepdims=True) * nb
    ex = np.sum((p - p_img) * u, axis=1)
    if pair_loss_db is not None:
        loss = pair_loss_db[r_arr, a_arr] + pair_loss_db[r_arr, b_arr]
    else:
        loss = np.zeros(ex.shape[0])
    order = np.lexsort((ex, loss, r_arr))
    first = order[np.r_[True, r_arr[order][1:] != r_arr[order][:-1]]]
    rows = r_arr[first]
    fa[rows], fb[rows], extra[rows], loss_out[rows] = a_arr[first], b_arr[first], ex[first], loss[first]
    return DoubleReflections(fa, fb, extra, loss_out)


@dataclass(frozen=True)
class Observation:
    """What the receiver makes of S signals at one epoch (structure of arrays)."""

    cn0_dbhz: FloatArray
    """(S,) C/N0 [dB-Hz] (not rounded)."""
    tracked: BoolArray
    """(S,) received and above the tracking threshold."""
    multipath_m: FloatArray
    """(S,) code multipath of LOS signals and code tracking error of NLOS ones [m]."""
    noise_m: FloatArray
    """(S,) white code noise [m]."""
    doppler_noise_hz: FloatArray
    """(S,) Doppler noise [Hz]."""

    @property
    def pr_error_m(self) -> FloatArray:
        """(S,) pseudorange error added by the receiver [m]."""
        return np.asarray(self.multipath_m + self.noise_m)


class ReceiverErrors:
    """Stateful error processes of the receiver (per-satellite Gauss-Markov states), seeded.

    LOS code multipath ``sigma = multipath_los_m g(el) h``, ``g(el) = (0.15 + exp(-el / 20 deg)) / (0.15 +
    exp(-15 / 20))`` (1 at 15 deg, 0.26 at the zenith; the exponential elevation model of Euler and Goad 1991,
    Bull. Geod. 65), ``h = clip(10^(-(C/N0 - C/N0_nominal) / 20), 0.5, 4)`` larger for a LOS signal weaker than
    the nominal one at its elevation (an attenuated direct ray against the ground and facade reflections); NLOS
    code tracking error ``sigma = multipath_nlos_m clip(10^(-(C/N0 - 35) / 20), 0.5, 4)``; both Gauss-Markov
    with 10 s. White code noise ``code_noise_floor_m + code_noise_at_35dbhz_m 10^(-(C/N0 - 35) / 20)``.
    """

    def __init__(
        self,
        sats: npt.NDArray[np.str_],
        settings: GnssSettings,
        rng: np.random.Generator,
        errors: ErrorBudget | None = None,
    ) -> None:
        self.settings = settings
        self.errors = ErrorBudget() if errors is None else errors
        self.rng = rng
        self.index = {str(s): i for i, s in enumerate(sats)}
        n = len(sats)
        self.cn0_offset = settings.cn0_sat_sigma_db * rng.standard_normal(n)
        self.cn0_noise = settings.cn0_noise_db * rng.standard_normal(n)
        self.fading = settings.reflection_fading_db * rng.standard_normal(n)
        self.mp = rng.standard_normal(n)
        self.mp_nlos = rng.standard_normal(n)

    @staticmethod
    def _step(x: FloatArray, dt: float, tau: float, sigma: float, w: FloatArray) -> FloatArray:
        phi = math.exp(-dt / tau)
        return np.asarray(phi * x + sigma * math.sqrt(1 - phi * phi) * w)

    def advance(self, dt_s: float) -> None:
        """Propagate every error state by ``dt_s``."""
        s, r = self.settings, self.rng
        n = self.mp.shape[0]
        self.cn0_noise = self._step(self.cn0_noise, dt_s, 5.0, s.cn0_noise_db, r.standard_normal((n,)))
        self.fading = self._step(self.fading, dt_s, 3.0, s.reflection_fading_db, r.standard_normal((n,)))
        self.mp = self._step(self.mp, dt_s, 10.0, 1.0, r.standard_normal((n,)))
        self.mp_nlos = self._step(self.mp_nlos, dt_s, 10.0, 1.0, r.standard_normal((n,)))

    def observe(self, sig: EpochSignals) -> Observation:
        """C/N0, tracking, code multipath / tracking error, code and Doppler noise of the signals ``sig``."""
        s = self.settings
        idx = np.array([self.index[str(x)] for x in sig.sat], dtype=np.int64)
        sin_el = np.sin(np.maximum(sig.el_rad, 0.0))
        nominal = s.cn0_horizon_dbhz + (s.cn0_zenith_dbhz - s.cn0_horizon_dbhz) * np.sqrt(sin_el)
        cn0 = nominal + self.cn0_offset[idx] + self.cn0_noise[idx]
        nlos = sig.cls == int(SignalClass.NLOS)
        loss = np.where(nlos, sig.loss_db + np.abs(self.fading[idx]), sig.edge_loss_db)
        cn0 = cn0 - loss - np.where(sig.foliage, s.foliage_loss_db, 0.0)
        cn0 = np.minimum(cn0, 52.0)
        tracked = (sig.cls != int(SignalClass.BLOCKED)) & (cn0 >= s.cn0_threshold_dbhz)
        sigma = s.code_noise_floor_m + s.code_noise_at_35dbhz_m * 10.0 ** (-(cn0 - 35.0) / 20.0)
        el_deg = np.degrees(sig.el_rad)
        g_el = (0.15 + np.exp(-el_deg / 20.0)) / (0.15 + math.exp(-15.0 / 20.0))
        h_los = np.clip(10.0 ** (-(cn0 - nominal) / 20.0), 0.5, 4.0)
        h_nlos = np.clip(10.0 ** (-(cn0 - 35.0) / 20.0), 0.5, 4.0)
        mp = np.zeros(idx.shape[0])
        if self.errors.multipath:
            mp = np.where(~nlos, s.multipath_los_m * g_el * h_los * self.mp[idx], 0.0)
        if self.errors.facade_multipath:
            mp = mp + sig.los_multipath_m
        if self.errors.nlos_tracking:
            mp = mp + np.where(nlos, s.multipath_nlos_m * h_nlos * self.mp_nlos[idx], 0.0)
        noise = sigma * self.rng.standard_normal(idx.shape[0])
        d_sigma = s.doppler_noise_hz * 10.0 ** (-(cn0 - 45.0) / 20.0) * np.where(nlos, 2.0, 1.0)
        d_err = d_sigma * self.rng.standard_normal(idx.shape[0])
        return Observation(cn0, tracked, mp, noise, d_err)
