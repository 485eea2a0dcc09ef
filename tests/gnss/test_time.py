import datetime as dt

import numpy as np

from skyfactor.gnss.time import (
    datetime_to_gps,
    gps_leap_seconds,
    gps_to_datetime,
    gps_to_unix,
    gpst_to_bdt,
    time_diff_s,
    unix_to_gps,
)


def test_known_gps_weeks():
    # 2019-04-28 12:44:33.997 GPST is week 2051, TOW 45873.997 (UrbanNav HK, RTKLIB header).
    week, tow = datetime_to_gps(dt.datetime(2019, 4, 28, 12, 44, 33, 997000))
    assert week == 2051 and abs(tow - 45873.997) < 1e-6
    assert gps_to_datetime(2051, 45873.997) == dt.datetime(2019, 4, 28, 12, 44, 33, 997000)


def test_leap_seconds_and_unix_round_trip():
    assert gps_leap_seconds(dt.datetime(2019, 7, 12)) == 18
    assert gps_leap_seconds(dt.datetime(2016, 12, 31, 23, 59, 59)) == 17
    unix = dt.datetime(2019, 7, 12, 3, 0, 0, tzinfo=dt.UTC).timestamp()
    week, tow = unix_to_gps(unix)
    assert int(week[0]) == 2061 and abs(tow[0] - (5 * 86400 + 3 * 3600 + 18)) < 1e-6
    assert abs(gps_to_unix(week, tow)[0] - unix) < 1e-6


def test_bdt_offset_and_week_crossover():
    assert gpst_to_bdt(2051, 45874.0) == (2051 - 1356, 45860.0)
    assert gpst_to_bdt(2051, 5.0) == (2051 - 1356 - 1, 604791.0)
    np.testing.assert_allclose(time_diff_s([10.0, 604790.0], [604790.0, 10.0]), [20.0, -20.0])
