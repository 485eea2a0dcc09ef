"""Integrity: one conditioning rule for WLS and the graph, the pseudorange pre-check, gross errors, history.

The conditioning tests do not depend on what LAPACK raises: they run with ``numpy.linalg.inv`` replaced by a
version that raises for every ill-conditioned matrix and by one that never raises, and expect the same
statuses. The real-data tests measure what the thresholds are set against and check that one corrupted
pseudorange, satellite position or satellite clock ends in a flagged epoch or a fix within 100 m.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.estimation.graph import GraphOptimizer, GraphSettings, solve_graph
from skyfactor.estimation.integrity import (
    RCOND_MIN,
    IntegritySettings,
    gross_limit_m,
    history_outliers,
    ill_conditioned,
    normal_rcond,
    place_outliers,
    separation_outliers,
    separations,
    well_conditioned,
)
from skyfactor.estimation.solution import EpochStatus
from skyfactor.estimation.window import WindowSettings, solve_window
from skyfactor.estimation.wls import WlsSettings, _deleted, dops_from_el_az, solve_wls
from skyfactor.gnss.constants import C_MPS
from tests.real_data import SHARED_REAL
from tests.synthetic_gnss import GOOD, IONO_GPS, P_RX, MakeSkyTable, MakeSynthetic

NO_ATM = WlsSettings(systems=("G", "C"), elev_mask_rad=0.0)
"""WLS on G and C without an elevation mask (the sky geometries have satellites down to the horizon)."""

NEAR_LINE = [(80, 0, "G"), (80.5, 1, "G"), (81, 2, "G"), (79.5, 359, "G")]
"""Four GPS satellites within 1.5 deg of a line: rcond ~1e-15, which some LAPACK builds invert without a word."""
CLUSTER = [(80, 0, "G"), (80.5, 40, "G"), (81, 200, "G"), (79.5, 300, "G")]
"""Four GPS satellites within 1.5 deg of elevation but spread in azimuth: solvable (rcond ~1e-8), GDOP > 30."""
NO_CHECKS = IntegritySettings(gross_check=False, history_check=False)


def _one_place(syn_table: Any, epoch: int) -> Any:
    idx = np.flatnonzero(syn_table.epoch_index == epoch)
    p_sv = syn_table.p_sv_ecef_m.copy()
    p_sv[idx] = p_sv[idx[0]]
    return replace(syn_table, p_sv_ecef_m=p_sv)


# --- 1. One conditioning rule ---------------------------------------------------------------------------------


def test_ill_conditioned_decides_exactly_as_the_rule_and_keeps_rcond_bit_for_bit() -> None:
    """The Cholesky certificate only skips eigenvalues: over matrices from exactly singular through every
    decade around RCOND_MIN to well conditioned (and non-finite ones), ``bad`` is ``normal_rcond < RCOND_MIN``
    and the rcond of every uncertified matrix equals normal_rcond's bit for bit."""
    rng = np.random.default_rng(20261217)
    mats = []
    for nx in (4, 5, 6, 7):
        for decade in np.arange(-17.0, 1.0, 0.25):
            q, _ = np.linalg.qr(rng.normal(size=(nx, nx)))
            lam = np.r_[10.0**decade, rng.uniform(0.5, 2.0, nx - 1)] * rng.uniform(0.1, 1e6)
            scale = np.diag(10.0 ** rng.uniform(-3, 3, nx))
            mats.append(scale @ (q * lam) @ q.T @ scale)
        mats.append(np.full((nx, nx), 1.0))  # rank 1
        nan = np.eye(nx)
        nan[0, 1] = np.nan
        mats.append(nan)
    for m in mats:
        stack = m[None]
        rc = normal_rcond(stack)
        bad, rcond = ill_conditioned(stack)
        assert bad.tolist() == (~(rc >= RCOND_MIN)).tolist()
        assert np.isnan(rcond[0]) or rcond[0] == rc[0]
        if bad[0]:
            assert rcond[0] == rc[0]
    assert 0.2 < np.mean([bool(ill_conditioned(m[None])[0][0]) for m in mats]) < 0.8  # both sides covered
    n6 = [m for m in mats if m.shape == (6, 6)]
    bad6, rcond6 = ill_conditioned(np.stack(n6))  # batched: the same answers as one at a time
    assert bad6.tolist() == [bool(ill_conditioned(m[None])[0][0]) for m in n6]
    assert np.array_equal(rcond6[bad6], normal_rcond(np.stack(n6))[bad6])
    assert well_conditioned(np.stack(n6)).tolist() == (~bad6).tolist()


def test_rcond_is_scale_free_and_rejects_singular_and_non_finite_matrices() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(8, 4))
    n = a.T @ a
    d = np.diag([1e-3, 1.0, 1e4, 1e7])
    assert normal_rcond(d @ n @ d) == pytest.approx(float(normal_rcond(n)), rel=1e-9)  # equilibrated
    assert normal_rcond(np.eye(5)) == 1.0
    rank3 = a[:, :3] @ rng.normal(size=(3, 4))
    assert normal_rcond(rank3.T @ rank3) < 1e-14 < RCOND_MIN
    bad = n.copy()
    bad[0, 1] = bad[1, 0] = np.nan
    zero_col = n.copy()
    zero_col[2, :] = zero_col[:, 2] = 0.0
    assert normal_rcond(np.stack([bad, zero_col, n])).tolist()[:2] == [0.0, 0.0]
    assert well_conditioned(np.stack([n, rank3.T @ rank3])).tolist() == [True, False]
    with pytest.raises(ValueError, match=r"\(\.\.\., n, n\) matrices, got shape \(3, 4\)"):
        normal_rcond(np.zeros((3, 4)))


def _inv_raising(a: np.ndarray) -> np.ndarray:
    """``inv`` of a build that raises for anything ill-conditioned (condition number > 1e12)."""
    if np.any(np.linalg.cond(a) > 1e12):
        raise np.linalg.LinAlgError("Singular matrix")
    return np.asarray(_REAL_INV(a))


def _inv_silent(a: np.ndarray) -> np.ndarray:
    """``inv`` of a build that never raises (the pseudo-inverse of exactly singular matrices)."""
    return np.asarray(np.linalg.pinv(a))


_REAL_INV = np.linalg.inv


@pytest.mark.parametrize("inv", [_REAL_INV, _inv_raising, _inv_silent], ids=["numpy", "raising", "silent"])
def test_statuses_do_not_depend_on_what_lapack_raises(
    sky_table: MakeSkyTable, synthetic_table: MakeSynthetic, inv: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Exactly singular, nearly singular and well-conditioned epochs: the same statuses on every 'build'."""
    monkeypatch.setattr(np.linalg, "inv", inv)
    syn = synthetic_table(n_epochs=3, seed=4)
    t = _one_place(syn.table, 1)  # all satellites of epoch 1 at one place: exactly singular
    wls = solve_wls(t, IONO_GPS)
    fg = solve_graph(t, IONO_GPS)
    assert list(wls.status) == list(fg.status) == ["ok", "singular", "ok"]
    assert wls.reason[1] == fg.reason[1] and wls.reason[1].startswith("singular normal equations (rcond ")
    x0 = np.tile(P_RX + 100.0, (3, 1))
    sky = sky_table([GOOD, NEAR_LINE, CLUSTER])
    s = solve_wls(sky, None, NO_ATM, x0_ecef_m=x0)
    assert list(s.status) == ["ok", "singular", "gdop"]
    assert float(s.reason[1].split("rcond ")[1].split(" <")[0]) < 1e-13  # far from the threshold
    assert s.reason[2].startswith("GDOP ")


@pytest.mark.parametrize("optimizer", list(GraphOptimizer))
def test_graph_applies_the_rule_before_gtsam(sky_table: MakeSkyTable, optimizer: GraphOptimizer) -> None:
    """The nearly singular epoch is singular for the graph too (GTSAM alone may eliminate it), with WLS's
    reason; the solvable but badly conditioned one is rejected by GDOP in both."""
    x0 = np.tile(P_RX + 100.0, (3, 1))
    sky = sky_table([GOOD, NEAR_LINE, CLUSTER])
    wls = solve_wls(sky, None, NO_ATM, x0_ecef_m=x0)
    fg = solve_graph(sky, None, GraphSettings(wls=NO_ATM, optimizer=optimizer))
    assert list(fg.status) == list(wls.status) == ["ok", "singular", "gdop"]
    assert fg.reason[1].startswith("singular normal equations")


def test_dops_follow_the_same_rule() -> None:
    el_line, az_line = np.deg2rad([e for e, _, _ in NEAR_LINE]), np.deg2rad([a for _, a, _ in NEAR_LINE])
    el_cl, az_cl = np.deg2rad([e for e, _, _ in CLUSTER]), np.deg2rad([a for _, a, _ in CLUSTER])
    assert np.isnan(dops_from_el_az(el_line, az_line)).all()
    gdop = dops_from_el_az(el_cl, az_cl)[0]
    assert 1000.0 < gdop < 10000.0


# --- 2. Pseudorange pre-check and the hidden cause of "0 satellites for 3 unknowns" -------------------------


@pytest.mark.parametrize("field", ["dt_sv_s", "tgd_s"])
def test_a_satellite_clock_or_group_delay_off_by_a_second_is_left_out_with_a_reason(
    synthetic_table: MakeSynthetic, field: str
) -> None:
    syn = synthetic_table(n_epochs=6, seed=5)
    t = syn.table
    g02 = t.sat == "G02"
    value = getattr(t, field).copy()
    value[g02] += 1.0
    bad = replace(t, **{field: value})
    sol = solve_wls(bad, IONO_GPS)
    clean = solve_wls(t, IONO_GPS, exclude=g02)
    assert sol.ok.all()
    np.testing.assert_allclose(sol.p_ecef_m, clean.p_ecef_m, atol=1e-6)
    assert sol.record_reason is not None
    assert all("G02: pr + c*dt_sv" in r and "beyond any geometry" in r for r in sol.record_reason[g02])
    assert not sol.used[g02].any() and (sol.record_reason[~g02] == "").all()
    fg = solve_graph(bad, IONO_GPS)
    assert fg.ok.all() and fg.record_reason is not None and (fg.record_reason == sol.record_reason).all()
    np.testing.assert_allclose(fg.p_ecef_m, sol.p_ecef_m, atol=1e-6)


def test_without_the_checks_the_reason_names_the_divergence_not_a_satellite_count(
    synthetic_table: MakeSynthetic,
) -> None:
    syn = synthetic_table(n_epochs=4, seed=5)
    t = syn.table
    dts = t.dt_sv_s.copy()
    dts[t.sat == "G02"] += 1.0
    ws = WlsSettings(integrity=IntegritySettings(pr_check=False, max_exclusions=0))
    sol = solve_wls(replace(t, dt_sv_s=dts), IONO_GPS, ws)
    assert not sol.ok.any()
    assert not any("0 satellites for" in r for r in sol.reason)
    assert all(st == EpochStatus.DIVERGED.value for st in sol.status), sol.reason
    assert all(("diverged" in r) or ("not converged" in r) for r in sol.reason)
    # With the exclusion search (but still no pre-check) every epoch is recovered without G02.
    rec = solve_wls(
        replace(t, dt_sv_s=dts), IONO_GPS, WlsSettings(integrity=IntegritySettings(pr_check=False))
    )
    assert rec.ok.all() and not rec.used[t.sat == "G02"].any()


# --- 3. Gross errors --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("error_m", [1e5, -3e5, 7e5])
def test_a_wrong_digit_in_one_pseudorange_is_left_out_and_the_epoch_recovered(
    synthetic_table: MakeSynthetic, error_m: float
) -> None:
    syn = synthetic_table(n_epochs=15, seed=6)
    t = syn.table
    r = int(t.epoch_start[7]) + 4
    pr = t.pr_m.copy()
    pr[r] += error_m
    sol = solve_wls(replace(t, pr_m=pr), IONO_GPS)
    ref = solve_wls(t, IONO_GPS)
    assert sol.ok.all()
    assert np.linalg.norm(sol.p_ecef_m - ref.p_ecef_m, axis=1).max() < 100.0
    assert not sol.used[r] and sol.record_reason is not None
    assert sol.record_reason[r].startswith(f"{t.sat[r]}: ")
    fg = solve_graph(replace(t, pr_m=pr), IONO_GPS)
    assert list(fg.status) == list(sol.status) and not fg.used[r]
    np.testing.assert_allclose(fg.p_ecef_m, sol.p_ecef_m, atol=1e-6)


def test_a_gross_error_that_no_exclusion_may_clear_is_suspect(synthetic_table: MakeSynthetic) -> None:
    syn = synthetic_table(n_epochs=15, seed=6)
    t = syn.table
    r = int(t.epoch_start[3]) + 2
    p_sv = t.p_sv_ecef_m.copy()
    p_sv[r] *= 1.0 + 4e3 / np.linalg.norm(p_sv[r])  # the satellite 4 km higher than it is
    ws = WlsSettings(integrity=IntegritySettings(max_exclusions=0))
    sol = solve_wls(replace(t, p_sv_ecef_m=p_sv), IONO_GPS, ws)
    assert sol.status[3] == EpochStatus.SUSPECT.value
    assert (
        sol.reason[3].startswith(f"gross error: {t.sat[r]} ")
        and "off the others' fix (limit" in sol.reason[3]
    )
    assert np.isnan(sol.p_ecef_m[3]).all() and sol.n_sats[3] == 0
    assert (np.delete(sol.status, 3) == "ok").all()
    fg = solve_graph(replace(t, p_sv_ecef_m=p_sv), IONO_GPS, GraphSettings(wls=ws))
    assert list(fg.status) == list(sol.status) and fg.reason[3] == sol.reason[3]


def test_gross_limit_scales_with_the_recording_within_its_bounds() -> None:
    rng = np.random.default_rng(1)
    s = IntegritySettings()
    red = np.full(2000, 0.5)
    assert gross_limit_m(rng.normal(0, 0.3, 2000), red, s) == pytest.approx(s.gross_floor_m)
    assert gross_limit_m(rng.normal(0, 8.0, 2000), red, s) == pytest.approx(50 * 8.0, rel=0.1)
    assert gross_limit_m(rng.normal(0, 100.0, 2000), red, s) == s.gross_error_m
    assert gross_limit_m(rng.normal(0, 1.0, 50), red[:50], s) == s.gross_error_m  # too few to scale
    assert gross_limit_m(rng.normal(0, 8.0, 2000), np.full(2000, 0.001), s) == s.gross_error_m  # untestable


# --- 4. History ---------------------------------------------------------------------------------------------


def test_a_fix_off_both_neighbours_is_an_outlier_and_a_fast_drive_is_not() -> None:
    rng = np.random.default_rng(2)
    t = np.arange(40, dtype=float)
    p = np.zeros((40, 3))
    p[:, 0] = 30.0 * t + rng.normal(0.0, 20.0, 40)  # 108 km/h with 20 m noise
    pdop = np.full(40, 2.0)
    ok = np.ones(40, dtype=bool)
    assert not history_outliers(t, p, pdop, ok)[0].any()
    for k in (0, 17, 39):
        q = p.copy()
        q[k, 1] += 3000.0  # 3 km sideways: beyond 100 m/s * 1 s + 300 m * (2 + 2)
        out, why = history_outliers(t, q, pdop, ok)
        assert np.flatnonzero(out).tolist() == [k]
        assert why[k].startswith("jump 3e+03 m to both neighbours (allowed 1.")
    q = p.copy()
    q[17:19, 1] += 3000.0  # two fixes agreeing with each other: not the odd one out
    assert not history_outliers(t, q, pdop, ok)[0].any()
    gap = t.copy()
    gap[18:] += 1000.0  # neighbours beyond history_max_gap_s are not compared
    q = p.copy()
    q[17, 1] += 3000.0
    assert not history_outliers(gap, q, pdop, ok)[0][17]


def test_history_flags_are_suspect_in_wls_and_graph(synthetic_table: MakeSynthetic) -> None:
    syn = synthetic_table(n_epochs=8, seed=9)
    t = syn.table
    e = np.flatnonzero(t.epoch_index == 4)
    p_sv = t.p_sv_ecef_m.copy()
    pr = t.pr_m.copy()
    # Every satellite of epoch 4 consistent with a receiver 20 km east: a fix that jumps, with no gross error.
    shift = np.array([20e3, 0.0, 0.0])
    d_new = np.linalg.norm(p_sv[e] - (syn.p_true_ecef_m[4] + shift), axis=1)
    d_old = np.linalg.norm(p_sv[e] - syn.p_true_ecef_m[4], axis=1)
    pr[e] += d_new - d_old
    bad = replace(t, pr_m=pr)
    sol = solve_wls(bad, IONO_GPS)
    fg = solve_graph(bad, IONO_GPS)
    assert list(sol.status) == list(fg.status) == ["ok"] * 4 + ["suspect"] + ["ok"] * 3
    assert sol.reason[4].startswith("jump 2e+04 m to both neighbours")
    assert solve_wls(bad, IONO_GPS, WlsSettings(integrity=NO_CHECKS)).ok.all()


def test_window_leaves_out_what_wls_left_out(synthetic_table: MakeSynthetic) -> None:
    syn = synthetic_table(n_epochs=6, seed=5)
    t = syn.table
    dts = t.dt_sv_s.copy()
    dts[t.sat == "C02"] += 1.0  # C02 is one of three BeiDou satellites: the epoch's majority decides
    sol = solve_window(replace(t, dt_sv_s=dts), IONO_GPS, WindowSettings(doppler=False))
    assert sol.ok.all() and not sol.used[t.sat == "C02"].any()
    assert sol.record_reason is not None and all(
        "C02: pr + c*dt_sv" in r for r in sol.record_reason[t.sat == "C02"]
    )


def test_integrity_settings_are_validated() -> None:
    with pytest.raises(
        ConfigError, match="integrity setting gross_error_m must be a finite number > 0, got nan"
    ):
        IntegritySettings(gross_error_m=float("nan"))
    with pytest.raises(ConfigError, match=r"min_redundancy must be in \(0, 1\), got 1.5"):
        IntegritySettings(min_redundancy=1.5)
    with pytest.raises(ConfigError, match="max_exclusions must be an integer >= 0, got -1"):
        IntegritySettings(max_exclusions=-1)
    with pytest.raises(
        ConfigError, match=r"gross_floor_m \(2000.0\) must not exceed gross_error_m \(1000.0\)"
    ):
        IntegritySettings(gross_floor_m=2000.0)


# --- Solution separation --------------------------------------------------------------------------------------


def _linear_epoch(rng: np.random.Generator, n: int) -> tuple[Any, ...]:
    """One epoch of ``n`` records of one clock: elevations, azimuths, variances and the ENU/clock rows."""
    el = np.radians(rng.uniform(15.0, 85.0, n))
    az = np.radians(rng.uniform(0.0, 360.0, n))
    var = rng.uniform(1.0, 16.0, n)
    h = np.column_stack([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el), np.ones(n)])
    return el, az, var, h


def _wls(h: Any, var: Any, y: Any) -> Any:
    w = 1.0 / var
    return np.linalg.solve(h.T @ (h * w[:, None]), h.T @ (w * y))


def test_separation_is_the_move_of_the_fix_without_the_record() -> None:
    """The linearised separation of each record equals the change of the least-squares position when that
    record is solved away (random geometries and weights, seeded)."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        n = int(rng.integers(6, 14))
        el, az, var, h = _linear_epoch(rng, n)
        y = h @ np.array([3.0, -2.0, 1.0, 50.0]) + rng.normal(0.0, np.sqrt(var))
        y[int(rng.integers(0, n))] += 300.0
        x = _wls(h, var, y)
        resid = y - h @ x
        sep = separations(resid, var, el, az, np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
                          np.ones(n, dtype=bool), 1, 1)  # fmt: skip
        for i in range(n):
            keep = np.arange(n) != i
            moved = float(np.linalg.norm(_wls(h[keep], var[keep], y[keep])[:3] - x[:3]))
            assert sep[i] == pytest.approx(moved, rel=1e-6, abs=1e-6)


def test_an_epoch_hanging_on_one_record_is_an_outlier_and_names_it() -> None:
    """A blunder on the worst-checked record of a chi-square failing epoch moves the fix more than the limit:
    that epoch is flagged with the satellite and the separation; an epoch that does not fail the chi-square
    test, or whose blunder sits on a well-checked record, is not."""
    rng = np.random.default_rng(7)
    n = 7
    el, az, var, h = _linear_epoch(rng, n)
    var[:] = 1.0
    x_true = np.array([0.0, 0.0, 0.0, 10.0])
    y0 = h @ x_true + rng.normal(0.0, 1.0, n)
    q = np.linalg.inv(h.T @ h)
    redundancy = 1.0 - np.einsum("ia,ab,ib->i", h, q, h)
    weak = int(np.argmin(np.where(redundancy >= 0.1, redundancy, np.inf)))
    strong = int(np.argmax(redundancy))
    labels = np.array([f"G{k + 1:02d}" for k in range(n)])
    resid_l, fail_l = [], []
    for target, error_m in ((weak, 3000.0), (strong, 3000.0), (weak, 0.0)):
        y = y0.copy()
        y[target] += error_m
        resid_l.append(y - h @ _wls(h, var, y))
        fail_l.append(error_m > 0.0)
    resid = np.concatenate(resid_l)
    ep = np.repeat(np.arange(3), n)
    tile = (np.tile(el, 3), np.tile(az, 3), np.ones(3 * n))
    sep = separations(resid, tile[2], tile[0], tile[1], np.zeros(3 * n, dtype=np.int64), ep,
                      np.ones(3 * n, dtype=bool), 3, 1)  # fmt: skip
    # the same blunder moves the fix more on a weakly checked record than on a well-checked one
    assert sep[n + strong] < 0.5 * sep[weak]
    limit = float(np.sqrt(sep[weak] * sep[n + strong]))
    settings = IntegritySettings(separation_limit_m=limit)
    out, why = separation_outliers(
        resid, tile[2], tile[0], tile[1], np.zeros(3 * n, dtype=np.int64), ep, np.ones(3 * n, dtype=bool), 1,
        np.array(fail_l), np.tile(labels, 3), settings,
    )  # fmt: skip
    assert out.tolist() == [True, False, False]
    assert why[0].startswith(f"solution separation: leaving {labels[weak]} out moves the fix ")
    assert f"(limit {limit:.3g} m)" in why[0]


def test_wls_flags_an_epoch_hanging_on_one_record_only_when_the_test_is_on(
    synthetic_table: MakeSynthetic,
) -> None:
    syn = synthetic_table(n_epochs=15, seed=6)
    t = syn.table
    r = int(t.epoch_start[3]) + 2
    pr = t.pr_m.copy()
    pr[r] += 5000.0
    bad = replace(t, pr_m=pr)
    quiet = IntegritySettings(gross_check=False, history_check=False)
    off = solve_wls(bad, IONO_GPS, WlsSettings(integrity=quiet))
    assert off.ok.all()  # the default leaves it to the chi-square statistic
    on = WlsSettings(integrity=replace(quiet, separation_check=True, separation_limit_m=100.0))
    sol = solve_wls(bad, IONO_GPS, on)
    assert sol.status[3] == EpochStatus.SUSPECT.value, sol.reason[3]
    assert sol.reason[3].startswith(f"solution separation: leaving {t.sat[r]} out moves the fix ")
    assert sol.reason[3].endswith("(limit 100 m)")
    assert np.isnan(sol.p_ecef_m[3]).all()
    assert (np.delete(sol.status, 3) == "ok").all()


# --- Real recordings: what the thresholds are measured against, and mutations -----------------------------------

REAL = {
    "hk_tst_20190428_ublox_kinematic": ("COM3_190428_124409.obs", ["hksc1180.19n", "hksc1180.19b"], 1741),
    "nagoya_static_20240624_mosaicx5": ("rover.obs", ["base.nav"], 301),
    "gsi0759_20050402_gps_static": ("07590920.05o", ["07590920.05n"], 115),
}


def _load(name: str) -> Any:
    folder = SHARED_REAL / name
    if not folder.exists():
        pytest.skip(f"shared real data not available: {folder} (set SKYFACTOR_SHARED_DATA to its folder)")
    from skyfactor.experiments.spp import load_rinex

    obs, navs, _ = REAL[name]
    _, nav, table = load_rinex(folder / obs, [folder / n for n in navs], ("G", "C", "E"))
    return table, nav


@pytest.mark.parametrize("name", sorted(REAL))
def test_no_real_epoch_is_flagged_and_the_margins_are_wide(name: str) -> None:
    table, nav = _load(name)
    ws = WlsSettings()
    sol = solve_wls(table, nav.iono_gps, ws, iono_bds=nav.iono_bds)
    assert int(sol.ok.sum()) == REAL[name][2]
    assert EpochStatus.SUSPECT.value not in set(sol.status)
    assert sol.record_reason is None or (sol.record_reason == "").all()
    dres, red = _deleted(table, ws, sol)
    ok_rec = sol.ok[table.epoch_index] & (red >= ws.integrity.min_redundancy)
    limit = gross_limit_m(np.where(sol.ok[table.epoch_index], dres, np.nan), red, ws.integrity)
    assert (
        np.nanmax(np.abs(dres[ok_rec])) < 0.8 * limit
    )  # measured: 198 / 422 m HK, 2.4 / 49 Nagoya, 4.9 / 53 GSI
    t = table.week * 604800.0 + table.tow_s
    tight = replace(ws.integrity, max_speed_mps=0.5 * ws.integrity.max_speed_mps,
                    max_range_error_m=0.5 * ws.integrity.max_range_error_m)  # fmt: skip
    assert not history_outliers(t, sol.p_ecef_m, sol.dops[:, 1], sol.ok, tight)[
        0
    ].any()  # 2x margin (measured: 8x)


@pytest.mark.parametrize("name", sorted(REAL))
def test_no_real_epoch_hangs_on_one_record_beyond_the_separation_limit(name: str) -> None:
    """The solution-separation limit is above every real separation (measured: largest separation of the
    most suspicious record of a chi-square failing epoch 213 m in Hong Kong, 1078 of 1741 epochs failing;
    no Nagoya or GSI epoch fails the test), so no real epoch is flagged by it."""
    table, nav = _load(name)
    ws = WlsSettings(integrity=IntegritySettings(separation_limit_m=1.0))
    sol = solve_wls(table, nav.iono_gps, replace(ws, integrity=IntegritySettings(separation_check=False)),
                    iono_bds=nav.iono_bds)  # fmt: skip
    sys_col = np.zeros(table.sat.size, dtype=np.int64)
    for j, sname in enumerate(ws.systems):
        sys_col[table.system == sname] = j
    failing = sol.ok & (sol.chi2 > sol.chi2_threshold)
    args = (sol.residual_m, sol.var_m2, sol.el_rad, sol.az_rad, sys_col, table.epoch_index,
            np.isfinite(sol.residual_m), len(ws.systems), failing, table.sat)  # fmt: skip
    out, why = separation_outliers(*args, ws.integrity)  # every failing epoch with a separation above 1 m
    seps = np.array([float(w.split(" moves the fix ")[1].split(" m")[0]) for w in why[out]])
    assert seps.size == 0 or float(seps.max()) < 0.8 * IntegritySettings().separation_limit_m, seps.max()
    assert not separation_outliers(*args)[0].any()


@pytest.mark.parametrize("name", sorted(REAL))
def test_one_corrupted_record_gives_a_flag_or_a_fix_within_100_m(name: str) -> None:
    table, nav = _load(name)
    ref = solve_wls(table, nav.iono_gps, iono_bds=nav.iono_bds)
    rng = np.random.default_rng(11)
    used = np.flatnonzero(ref.used)
    for kind in ("digit", "orbit", "clock"):
        r = int(rng.choice(used))
        pr, p_sv, dts = table.pr_m.copy(), table.p_sv_ecef_m.copy(), table.dt_sv_s.copy()
        if kind == "digit":
            pr[r] += float(rng.integers(1, 10)) * 10.0 ** float(rng.integers(5, 7))
        elif kind == "orbit":
            p_sv[r] *= 1.0 + float(rng.uniform(2e3, 5e3)) / np.linalg.norm(p_sv[r])
        else:
            dts[table.sat == table.sat[r]] += 1.0  # the satellite's clock, in every epoch
        bad = replace(table, pr_m=pr, p_sv_ecef_m=p_sv, dt_sv_s=dts)
        sol = solve_wls(bad, nav.iono_gps, iono_bds=nav.iono_bds)
        # Against the clean data without the records the checks left out (leaving out a broken satellite may
        # move an urban fix by more than 100 m from the one that used it intact, rightly).
        out = np.zeros(table.sat.size, dtype=bool) if sol.record_reason is None else sol.record_reason != ""
        assert out.sum() <= (table.sat == table.sat[r]).sum()
        ref_out = solve_wls(table, nav.iono_gps, iono_bds=nav.iono_bds, exclude=out) if out.any() else ref
        d = np.linalg.norm(sol.p_ecef_m - ref_out.p_ecef_m, axis=1)
        assert not np.any(sol.ok & ref_out.ok & ~(d <= 100.0)), (kind, np.nanmax(d[sol.ok & ref_out.ok]))
        assert np.all(out <= (table.sat == table.sat[r]))  # only the corrupted satellite is left out
        e = int(table.epoch_index[r])
        assert sol.ok[e] or sol.status[e] == EpochStatus.SUSPECT.value, (kind, sol.status[e], sol.reason[e])
        assert not any("0 satellites for" in x for x in sol.reason)
    assert C_MPS > 0


def test_a_fix_where_no_receiver_can_be_is_suspect_in_wls_graph_and_window(
    synthetic_table: MakeSynthetic,
) -> None:
    """Pseudoranges consistent with a point 500 km under the ground (as the other root of a zero-redundancy
    geometry is): the fix is exact, the residuals small, so only the place test can tell; every estimator
    flags it, and switching the history test off does not switch the place test off."""
    syn = synthetic_table(n_epochs=4, seed=3)
    t = syn.table
    p_sv = t.p_sv_ecef_m
    down = -500e3 * syn.p_true_ecef_m / np.linalg.norm(syn.p_true_ecef_m, axis=1)[:, None]
    p_in = syn.p_true_ecef_m + down
    ep = t.epoch_index
    pr = (
        t.pr_m
        + np.linalg.norm(p_sv - p_in[ep], axis=1)
        - np.linalg.norm(p_sv - syn.p_true_ecef_m[ep], axis=1)
    )
    inside = replace(t, pr_m=pr)
    for sol in (
        solve_wls(inside, IONO_GPS),
        solve_graph(inside, IONO_GPS),
        solve_window(inside, IONO_GPS, WindowSettings()),
        solve_wls(inside, IONO_GPS, WlsSettings(integrity=IntegritySettings(history_check=False))),
    ):
        assert list(sol.status) == ["suspect"] * 4, (sol.status, sol.reason)
        assert "km below the Earth's surface" in str(sol.reason[0])
        assert np.isnan(sol.p_ecef_m).all()
    ok, why = place_outliers(np.stack([syn.p_true_ecef_m[0], p_in[0], 3.0 * syn.p_true_ecef_m[0]]),
                             np.array([True, True, True]))  # fmt: skip
    assert ok.tolist() == [False, True, True]
    assert why[0] == "" and "below" in why[1] and "above" in why[2]
    assert not place_outliers(p_in[:1], np.array([False]))[0][0]  # an unsolved epoch is left as it is
