"""GNSS time scales: GPS week + seconds of week (float64) internally, UTC only at the edges.

BeiDou time is GPST - 14 s; Galileo system time is aligned with GPST; GLONASS time is UTC(SU) + 3 h.
"""

from __future__ import annotations

import datetime as _dt

import numpy as np
import numpy.typing as npt

from .constants import BDT_MINUS_GPST_S, SECONDS_PER_WEEK

__all__ = [
    "GPS_EPOCH",
    "LEAP_SECONDS_TABLE",
    "datetime_to_gps",
    "gps_leap_seconds",
    "gps_to_datetime",
    "gps_to_unix",
    "gpst_to_bdt",
    "time_diff_s",
    "unix_to_gps",
]

GPS_EPOCH = _dt.datetime(1980, 1, 6)
"""Start of GPS time (week 0, second 0), a naive datetime in the GPST scale."""

LEAP_SECONDS_TABLE: tuple[tuple[_dt.datetime, int], ...] = (
    (_dt.datetime(2017, 1, 1), 18),
    (_dt.datetime(2015, 7, 1), 17),
    (_dt.datetime(2012, 7, 1), 16),
    (_dt.datetime(2009, 1, 1), 15),
    (_dt.datetime(2006, 1, 1), 14),
    (_dt.datetime(1999, 1, 1), 13),
    (_dt.datetime(1997, 7, 1), 12),
    (_dt.datetime(1996, 1, 1), 11),
    (_dt.datetime(1994, 7, 1), 10),
    (_dt.datetime(1993, 7, 1), 9),
    (_dt.datetime(1992, 7, 1), 8),
    (_dt.datetime(1991, 1, 1), 7),
    (_dt.datetime(1990, 1, 1), 6),
    (_dt.datetime(1988, 1, 1), 5),
    (_dt.datetime(1985, 7, 1), 4),
    (_dt.datetime(1983, 7, 1), 3),
    (_dt.datetime(1982, 7, 1), 2),
    (_dt.datetime(1981, 7, 1), 1),
)
"""GPST - UTC [s] from each UTC date on (IERS Bulletin C); newest first."""


def gps_leap_seconds(utc: _dt.datetime) -> int:
    """GPST - UTC in whole seconds at a UTC instant."""
    for start, leap in LEAP_SECONDS_TABLE:
        if utc >= start:
            return leap
    return 0


def datetime_to_gps(t: _dt.datetime) -> tuple[int, float]:
    """GPS week and seconds of week of a naive datetime already in the GPST scale."""
    delta = t - GPS_EPOCH
    total_s = delta.days * 86400.0 + delta.seconds + delta.microseconds * 1e-6
    week = int(total_s // SECONDS_PER_WEEK)
    return week, total_s - week * SECONDS_PER_WEEK


def gps_to_datetime(week: int, tow_s: float) -> _dt.datetime:
    """Naive datetime in the GPST scale of a GPS week and seconds of week."""
    return GPS_EPOCH + _dt.timedelta(seconds=week * SECONDS_PER_WEEK + tow_s)


def unix_to_gps(unix_s: npt.ArrayLike) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """GPS week and seconds of week of UNIX (UTC) timestamps, leap seconds applied (vectorised)."""
    u = np.atleast_1d(np.asarray(unix_s, dtype=np.float64))
    gps_epoch_unix = 315_964_800.0
    leaps = np.array([_leap_at_unix(x) for x in u], dtype=np.float64)
    total = u - gps_epoch_unix + leaps
    week = np.floor(total / SECONDS_PER_WEEK).astype(np.int64)
    return week, total - week * SECONDS_PER_WEEK


def gps_to_unix(week: npt.ArrayLike, tow_s: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """UNIX (UTC) timestamps of GPS week + seconds of week, leap seconds removed (vectorised)."""
    total = np.asarray(week, dtype=np.float64) * SECONDS_PER_WEEK + np.asarray(tow_s, dtype=np.float64)
    approx_unix = np.atleast_1d(total + 315_964_800.0)
    leaps = np.array([_leap_at_unix(x - 18.0) for x in approx_unix], dtype=np.float64)
    return approx_unix - leaps


def _leap_at_unix(unix_s: float) -> int:
    return gps_leap_seconds(_dt.datetime(1970, 1, 1) + _dt.timedelta(seconds=float(unix_s)))


def gpst_to_bdt(week: int, tow_s: float) -> tuple[int, float]:
    """BeiDou week and seconds of week of a GPST instant (BDT = GPST - 14 s, BDS week 0 = GPS week 1356)."""
    from .constants import BDS_WEEK_OFFSET

    tow = tow_s + BDT_MINUS_GPST_S
    wk = week - BDS_WEEK_OFFSET
    if tow < 0.0:
        tow += SECONDS_PER_WEEK
        wk -= 1
    return wk, tow


def time_diff_s(tow_a: npt.ArrayLike, tow_b: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``tow_a - tow_b`` [s] corrected for a week crossover (IS-GPS-200 20.3.3.4.3.1: fold into +-302400 s)."""
    d = np.asarray(tow_a, dtype=np.float64) - np.asarray(tow_b, dtype=np.float64)
    half = SECONDS_PER_WEEK / 2.0
    return np.where(d > half, d - SECONDS_PER_WEEK, np.where(d < -half, d + SECONDS_PER_WEEK, d))
