"""Nominal constellations: GEO stay put through the ephemeris module's GEO formulation, IGSO cross at 118 E,
records describe one orbit, and the RINEX file reproduces the states."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from skyfactor.experiments.simulation.orbits import BDS_GEO_LONGITUDES_DEG, BDS_IGSO, nominal_nav
from skyfactor.gnss.ephemeris import satellite_states
from skyfactor.gnss.frames import ecef_to_llh
from skyfactor.gnss.rinex_nav import read_nav, write_nav

WEEK, TOW = 2061, 441018.0


def _nav(seed: int = 1):  # type: ignore[no-untyped-def]
    return nominal_nav(("G", "C", "E"), WEEK, TOW, 4 * 3600.0, np.zeros(8), np.random.default_rng(seed))


def test_counts_per_constellation() -> None:
    nav = _nav()
    assert len(np.unique(nav.kepler["G"].sat)) == 31
    assert len(np.unique(nav.kepler["E"].sat)) == 24
    assert len(np.unique(nav.kepler["C"].sat)) == 24 + len(BDS_IGSO) + 5


def test_bds_geo_is_geostationary_at_its_slot() -> None:
    nav = _nav()
    sats = list(BDS_GEO_LONGITUDES_DEG)
    for dt in (0.0, 1800.0, 3 * 3600.0 + 17.0):
        st = satellite_states(nav, sats, WEEK, TOW + dt)
        assert st.ok.all()
        llh = ecef_to_llh(st.p_sv_ecef_m)
        np.testing.assert_allclose(
            np.degrees(llh[:, 1]) % 360, list(BDS_GEO_LONGITUDES_DEG.values()), atol=1e-6
        )
        np.testing.assert_allclose(np.degrees(llh[:, 0]), 0.0, atol=1e-6)
        assert np.all(np.linalg.norm(st.v_sv_ecef_mps, axis=1) < 1e-3)


def test_igso_figure_eight_centred_near_118e() -> None:
    nav = _nav()
    t = TOW + np.arange(0.0, 86400.0 - 3 * 3600, 600.0)
    lons, lats = [], []
    for tt in t:
        st = satellite_states(nav, list(BDS_IGSO), WEEK, min(tt, TOW + 4 * 3600.0))
        llh = ecef_to_llh(st.p_sv_ecef_m)
        lons.append(np.degrees(llh[:, 1]))
        lats.append(np.degrees(llh[:, 0]))
    lon, lat = np.array(lons), np.array(lats)
    assert np.all(np.abs(lon - 118.0) < 30.0)
    assert lat.max() > 30.0 and lat.min() < -30.0


def test_successive_records_describe_the_same_orbit() -> None:
    nav = _nav()
    k = nav.kepler["G"]
    sat = str(k.sat[0])
    idx = np.flatnonzero(k.sat == sat)
    assert idx.size >= 2
    t_mid = 0.5 * (k.toe_s[idx[0]] + k.toe_s[idx[1]])
    a = satellite_states(nav, [sat], WEEK, t_mid, eph_index=[0])
    b = satellite_states(nav, [sat], WEEK, t_mid, eph_index=[1])
    assert np.linalg.norm(a.p_sv_ecef_m - b.p_sv_ecef_m) < 1e-3
    assert abs(float(a.dt_sv_s[0] - b.dt_sv_s[0])) < 1e-12


def test_rinex_round_trip_reproduces_states(tmp_path: Path) -> None:
    nav = _nav()
    path = tmp_path / "nav.rnx"
    write_nav(path, nav)
    back = read_nav(path)
    sats = ["G05", "C01", "C08", "C20", "E11"]
    a = satellite_states(nav, sats, WEEK, TOW + 100.0)
    b = satellite_states(back, sats, WEEK, TOW + 100.0)
    assert b.ok.all()
    np.testing.assert_allclose(a.p_sv_ecef_m, b.p_sv_ecef_m, atol=1e-3)
    np.testing.assert_allclose(a.dt_sv_s, b.dt_sv_s, atol=1e-14)
    assert math.isclose(float(a.tgd_s[0]), float(b.tgd_s[0]), abs_tol=1e-15)
