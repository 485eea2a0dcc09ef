"""The receiver over a whole drive: epochs, clock, signals, observables (structure of arrays)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...gnss.constants import C_MPS
from .scene import ErrorBudget, GnssSettings, ReceiverBehaviour
from .signals import ReceiverClock, ReceiverErrors, SignalClass, SignalModel, carrier_hz
from .trajectory import Trajectory

__all__ = ["BUDGET_TERMS", "GnssRecording", "error_budget", "signal_stats", "simulate_gnss"]

BUDGET_TERMS = ("iono_resid_m", "tropo_resid_m", "eph_m", "multipath_m", "diffraction_m", "noise_m")
"""Per-signal error terms of a :class:`GnssRecording` (and columns of ``truth/signals.csv``), in the order the
error-budget summary prints them."""

CLOCK_JUMP_S = 1e-3
"""Size of a u-blox style receiver clock jump [s]."""

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class GnssRecording:
    """E epochs and M satellite records (every satellite above the horizon at every epoch).

    Records of one epoch are contiguous; ``received`` marks those written to the RINEX file.
    """

    week: int
    """GPS week of all epochs."""
    tow_s: FloatArray
    """(E,) receiver epoch tags, GPST seconds of week."""
    t_rel_s: FloatArray
    """(E,) epoch tags minus the start of the recording (the trajectory's time 0) [s]."""
    clock_bias_s: FloatArray
    """(E,) true receiver clock bias (GPS) [s]."""
    clock_drift_sps: FloatArray
    """(E,) true receiver clock drift [s/s]."""
    clock_jump_s: FloatArray
    """(E,) clock jump applied at each epoch [s] (0, or -+1 ms with ``[receiver] clock_jumps``)."""
    isb_s: dict[str, FloatArray]
    """Per constellation letter, (E,) inter-system bias relative to GPS [s]."""
    epoch_index: IntArray
    """(M,) epoch of each record."""
    sat: npt.NDArray[np.str_]
    """(M,) satellite id."""
    cls: IntArray
    """(M,) :class:`SignalClass` after the tracking threshold (BLOCKED = not received)."""
    nlos_excess_m: FloatArray
    """(M,) true excess path of the received signal [m] (0 unless NLOS; the truth's ``extra_delay_m`` column)."""
    facade_id: npt.NDArray[np.str_]
    """(M,) reflecting facade id or ''; a two-bounce path is written ``first+last`` (e.g. ``B004F1+B003F0``)."""
    cn0_dbhz: FloatArray
    """(M,) C/N0 [dB-Hz] (NaN if not received)."""
    el_rad: FloatArray
    """(M,) true elevation [rad]."""
    az_rad: FloatArray
    """(M,) true azimuth [rad]."""
    pr_m: FloatArray
    """(M,) pseudorange [m] (NaN if not received)."""
    doppler_hz: FloatArray
    """(M,) Doppler [Hz], positive for an approaching satellite (NaN if not received)."""
    pr_clean_m: FloatArray
    """(M,) pseudorange without noise and multipath [m] (for tests)."""
    rate_clean_mps: FloatArray
    """(M,) noise-free pseudorange rate [m/s] (for tests)."""
    iono_m: FloatArray
    """(M,) true ionospheric delay [m]."""
    iono_resid_m: FloatArray
    """(M,) true ionosphere minus the receiver's broadcast Klobuchar [m]."""
    tropo_resid_m: FloatArray
    """(M,) true troposphere minus the receiver's standard-atmosphere Saastamoinen [m]."""
    eph_m: FloatArray
    """(M,) broadcast orbit and clock error along the line of sight [m]."""
    multipath_m: FloatArray
    """(M,) code multipath (LOS) or code tracking error (NLOS) [m] (0 when not received)."""
    diffraction_m: FloatArray
    """(M,) extra path of a signal diffracted over a roof edge [m] (0 otherwise)."""
    noise_m: FloatArray
    """(M,) white code noise [m] (0 when not received)."""

    @property
    def received(self) -> npt.NDArray[np.bool_]:
        """(M,) the record is in the observation file."""
        return np.asarray(self.cls != int(SignalClass.BLOCKED))


def epoch_times_s(receiver: ReceiverBehaviour, n_epochs: int, rng: np.random.Generator) -> FloatArray:
    """(E,) epoch tags relative to the start [s]: intervals of ``1 / rate_hz``, some ``late_epoch_s`` longer,
    all shifted by a stamp offset drawn from ``stamp_offset_s`` (no draw when a setting is off)."""
    step = np.full(max(n_epochs - 1, 0), 1.0 / receiver.rate_hz)
    if receiver.late_epoch_probability > 0.0 and step.size:
        step = step + receiver.late_epoch_s * (rng.uniform(size=step.size) < receiver.late_epoch_probability)
    lo, hi = receiver.stamp_offset_s
    offset = float(rng.uniform(lo, hi)) if hi > lo else lo
    # stamps in RINEX's resolution (0.1 us), so the truth files and the observation file agree exactly
    return np.round(np.concatenate([[0.0], np.cumsum(step)]) + offset, 7)


def simulate_gnss(
    model: SignalModel,
    traj: Trajectory,
    week: int,
    tow0_s: float,
    n_epochs: int,
    settings: GnssSettings,
    rng: np.random.Generator,
    noise: bool = True,
    receiver: ReceiverBehaviour | None = None,
    errors: ErrorBudget | None = None,
    rng_receiver: np.random.Generator | None = None,
) -> GnssRecording:
    """Simulate ``n_epochs`` epochs starting at GPST ``(week, tow0_s)``; ``traj`` time 0 is ``tow0_s``.

    ``receiver`` sets the output rate, epoch stamps and clock jumps (None: ideal 1 Hz), ``errors`` the
    multipath switches (None: :class:`ErrorBudget`'s defaults); ``rng_receiver`` draws the epoch times (None:
    ``rng``). With ``noise`` False the clock is ideal and no noise, multipath or jump is added.
    """
    rx = ReceiverBehaviour() if receiver is None else receiver
    errs = ReceiverErrors(model.sats, settings, rng, errors)
    systems = sorted({str(s)[0] for s in model.sats})
    clock = ReceiverClock(
        bias_s=rng.uniform(*settings.clock_bias_s),
        drift_sps=rng.uniform(*settings.clock_drift_sps),
        isb_s={
            s: (rng.uniform(*settings.isb_s[s]) if s in settings.isb_s else 0.0) for s in systems if s != "G"
        },
    )
    if not noise:
        clock = ReceiverClock(0.0, 0.0, {s: 0.0 for s in clock.isb_s})
    out: dict[str, list[npt.NDArray[np.generic]]] = {}
    bias, drift, jumps = [], [], []
    isb: dict[str, list[float]] = {s: [] for s in clock.isb_s}
    t_rel = epoch_times_s(rx, n_epochs, rng if rng_receiver is None else rng_receiver)
    for k in range(n_epochs):
        jump = 0.0
        if k > 0:
            dt = float(t_rel[k] - t_rel[k - 1])
            if noise:
                w = rng.standard_normal(1 + len(clock.isb_s))
                clock.bias_s += clock.drift_sps * dt
                clock.drift_sps += settings.clock_drift_rw_sps_per_sqrt_s * math.sqrt(dt) * w[0]
                for j, s in enumerate(sorted(clock.isb_s)):
                    clock.isb_s[s] += 1e-10 * math.sqrt(dt) * w[1 + j]
                errs.advance(dt)
        if noise and rx.clock_jumps and abs(clock.bias_s) > 0.5 * CLOCK_JUMP_S:
            jump = -math.copysign(CLOCK_JUMP_S, clock.bias_s)
            clock.bias_s += jump
        bias.append(clock.bias_s)
        drift.append(clock.drift_sps)
        jumps.append(jump)
        for s in clock.isb_s:
            isb[s].append(clock.isb_s[s])
        t_true = float(t_rel[k]) - clock.bias_s
        state = traj.at(t_true)
        sig = model.evaluate(week, tow0_s + t_true, state.p_enu_m[0], state.v_enu_mps[0], t_true)
        obs = errs.observe(sig)
        mp, white, d_err = obs.multipath_m, obs.noise_m, obs.doppler_noise_hz
        if not noise:
            mp, white, d_err = np.zeros_like(mp), np.zeros_like(white), np.zeros_like(d_err)
        sys = sig.sat.astype("<U1")
        offset = np.array([clock.offset_s(str(s)) for s in sys])
        pr_clean = sig.range_m + C_MPS * offset
        rate_clean = sig.rate_mps + C_MPS * clock.drift_sps
        pr = pr_clean + mp + white
        lam = C_MPS / carrier_hz(sig.sat)
        dop = -rate_clean / lam + d_err
        tracked = obs.tracked
        if settings.outage_s > 0.0 and 0.0 <= t_rel[k] - settings.outage_start_s < settings.outage_s:
            tracked = np.zeros_like(tracked)  # under a structure: nothing received
        cls = np.where(tracked, sig.cls, int(SignalClass.BLOCKED))
        nan = np.full(cls.shape[0], np.nan)
        rec = cls != int(SignalClass.BLOCKED)
        ids = model.world.facades.ids
        facade_ids = np.array(
            [
                (
                    ("edge:" + ids[f] if dif else ("" if f1 < 0 else f"{ids[f1]}+") + ids[f])
                    if (f >= 0 and r)
                    else ""
                )
                for f, f1, r, dif in zip(sig.facade, sig.first_facade, rec, sig.diffracted, strict=True)
            ],
            dtype="<U16",
        )
        res = rx.cn0_resolution_dbhz
        cn0_out = np.round(obs.cn0_dbhz / res) * res if res > 0.0 else obs.cn0_dbhz
        cols: dict[str, npt.NDArray[np.generic]] = {
            "epoch_index": np.full(cls.shape[0], k, dtype=np.int64),
            "sat": sig.sat,
            "cls": cls.astype(np.int64),
            "nlos_excess_m": np.where(cls == int(SignalClass.NLOS), sig.nlos_excess_m, 0.0),
            "facade_id": facade_ids,
            "cn0_dbhz": np.where(rec, cn0_out, nan),
            "el_rad": sig.el_rad,
            "az_rad": sig.az_rad,
            "pr_m": np.where(rec, pr, nan),
            "doppler_hz": np.where(rec, dop, nan),
            "pr_clean_m": pr_clean,
            "rate_clean_mps": rate_clean,
            "iono_m": sig.iono_m,
            "iono_resid_m": sig.iono_resid_m,
            "tropo_resid_m": sig.tropo_resid_m,
            "eph_m": sig.eph_m,
            "multipath_m": np.where(rec, mp, 0.0),
            "diffraction_m": np.where(rec & sig.diffracted, sig.diffraction_m, 0.0),
            "noise_m": np.where(rec, white, 0.0),
        }
        for name, v in cols.items():
            out.setdefault(name, []).append(v)
    cat = {name: np.concatenate(v) for name, v in out.items()}

    def f64(name: str) -> FloatArray:
        return np.asarray(cat[name], dtype=np.float64)

    return GnssRecording(
        week=week,
        tow_s=tow0_s + t_rel,
        t_rel_s=t_rel,
        clock_bias_s=np.asarray(bias),
        clock_drift_sps=np.asarray(drift),
        clock_jump_s=np.asarray(jumps),
        isb_s={s: np.asarray(v) for s, v in isb.items()},
        epoch_index=cat["epoch_index"].astype(np.int64),
        sat=cat["sat"].astype("<U3"),
        cls=cat["cls"].astype(np.int64),
        nlos_excess_m=f64("nlos_excess_m"),
        facade_id=cat["facade_id"].astype("<U16"),
        cn0_dbhz=f64("cn0_dbhz"),
        el_rad=f64("el_rad"),
        az_rad=f64("az_rad"),
        pr_m=f64("pr_m"),
        doppler_hz=f64("doppler_hz"),
        pr_clean_m=f64("pr_clean_m"),
        rate_clean_mps=f64("rate_clean_mps"),
        iono_m=f64("iono_m"),
        iono_resid_m=f64("iono_resid_m"),
        tropo_resid_m=f64("tropo_resid_m"),
        eph_m=f64("eph_m"),
        multipath_m=f64("multipath_m"),
        diffraction_m=f64("diffraction_m"),
        noise_m=f64("noise_m"),
    )


def error_budget(rec: GnssRecording) -> dict[str, dict[str, float]]:
    """RMS [m] of each :data:`BUDGET_TERMS` term over the received signals, all and by class (``los``,
    ``nlos``), plus the true NLOS excess path; ``count`` the signals, ``iono_resid_fraction`` the RMS of the
    ionospheric residual over the RMS of the true delay."""
    out: dict[str, dict[str, float]] = {}
    for label, m in (
        ("all", rec.received),
        ("los", rec.cls == int(SignalClass.LOS)),
        ("nlos", rec.cls == int(SignalClass.NLOS)),
    ):
        row = {"count": float(np.sum(m))}
        for name in (*BUDGET_TERMS, "nlos_excess_m"):
            v = np.asarray(getattr(rec, name))[m]
            row[name] = float(np.sqrt(np.mean(v * v))) if v.size else math.nan
        iono = rec.iono_m[m]
        row["iono_resid_fraction"] = (
            row["iono_resid_m"] / float(np.sqrt(np.mean(iono**2))) if iono.size else math.nan
        )
        out[label] = row
    return out


def signal_stats(rec: GnssRecording) -> dict[str, float]:
    """Counts per epoch of received, LOS and NLOS satellites, and the NLOS fraction of received ones."""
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
