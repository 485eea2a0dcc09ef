"""Test helpers for the raw u-blox measurements (``ublox_msgs/RxmRAWX``): a small observation set of every
system with the quirks of real u-blox data, and a field-by-field comparison of records."""

from __future__ import annotations

import numpy as np

from skyfactor.gnss.obsdata import ObsData, ObsHeader

WEEK = 2051
TOWS = (45873.997, 45874.997, 45876.001, 45876.998)
"""Receiver epochs as a u-blox M8 stamps them: just off the second, with millisecond clock jumps."""
OBS_TYPES = {
    "C": ("C2I", "L2I", "D2I", "S2I"),
    "E": ("C1C", "L1C", "D1C", "S1C", "C7Q", "L7Q", "D7Q", "S7Q"),
    "G": ("C1C", "L1C", "D1C", "S1C", "C2L", "L2L", "D2L", "S2L"),
    "J": ("C1C", "L1C", "D1C", "S1C"),
    "R": ("C1C", "L1C", "D1C", "S1C"),
    "S": ("C1C", "L1C", "D1C", "S1C"),
}
SATS = ("G05", "G12", "E11", "C13", "C29", "R05", "R12", "J01", "S20")
SLOTS = {"R05": -4, "R12": 3}


def small_obs(seed: int = 0) -> ObsData:
    """Four epochs of every system with two signals on GPS and Galileo, LLI bits, a blank phase, values at the
    RINEX resolution (3 decimals, whole dB-Hz) and a satellite missing from one epoch."""
    rng = np.random.default_rng(seed)
    ep, sats = [], []
    for i in range(len(TOWS)):
        for s in SATS:
            if i == 2 and s == "E11":
                continue
            ep.append(i)
            sats.append(s)
    m = len(sats)
    sat = np.array(sats, dtype="<U3")
    codes = sorted({c for cs in OBS_TYPES.values() for c in cs})
    obs = {c: np.full(m, np.nan) for c in codes}
    lli = {c: np.zeros(m, np.int8) for c in codes}
    sysk = sat.astype("<U1")
    for s, cs in OBS_TYPES.items():
        rows = np.flatnonzero(sysk == s)
        for c in cs:
            if c[0] == "C":
                v = rng.uniform(2.0e7, 2.6e7, rows.size)
            elif c[0] == "L":
                v = rng.uniform(1.0e8, 1.4e8, rows.size)
            elif c[0] == "D":
                v = rng.uniform(-3500.0, 3500.0, rows.size)
            else:
                v = rng.integers(20, 50, rows.size).astype(np.float64)
            obs[c][rows] = np.round(v, 3)
    obs["L1C"][3] = np.nan  # a blank phase (G05... the record at row 3 of epoch 0)
    lli["L1C"][np.flatnonzero(sat == "G12")[1]] = 1  # a slip
    lli["L2I"][np.flatnonzero(sat == "C13")[2]] = 2  # half-cycle unresolved
    lli["L1C"][np.flatnonzero(sat == "R05")[3]] = 3
    header = ObsHeader(obs_types=OBS_TYPES, leap_seconds=18, glonass_slots=dict(SLOTS))
    n = len(TOWS)
    return ObsData(
        header=header,
        week=np.full(n, WEEK, np.int64),
        tow_s=np.array(TOWS),
        flag=np.zeros(n, np.int8),
        line=np.arange(1, n + 1),
        clock_offset_s=np.full(n, np.nan),
        epoch_index=np.array(ep, np.int32),
        sat=sat,
        obs=obs,
        lli=lli,
        ssi={c: np.zeros(m, np.int8) for c in codes},
        events=(),
        warnings=(),
    )


def assert_same_records(got: ObsData, want: ObsData) -> None:
    """Epochs, satellites, every observation and the LLI of every phase equal, field by field."""
    np.testing.assert_array_equal(got.week, want.week)
    np.testing.assert_array_equal(got.tow_s, want.tow_s)
    np.testing.assert_array_equal(got.epoch_index, want.epoch_index)
    assert got.sat.tolist() == want.sat.tolist()
    assert {s: set(c) for s, c in got.header.obs_types.items()} == {
        s: set(c) for s, c in want.header.obs_types.items() if s in got.header.obs_types
    }
    for code, values in want.obs.items():
        if not np.isfinite(values).any():
            continue
        np.testing.assert_array_equal(got.obs[code], values, err_msg=code)
        if code[0] == "L":
            has = np.isfinite(values)
            np.testing.assert_array_equal(got.lli[code][has], want.lli[code][has], err_msg=code)
