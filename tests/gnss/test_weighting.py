import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.gnss.weighting import (
    Cn0ElevationWeighting,
    RtklibWeighting,
    WeightingContext,
    WeightingModel,
    weighting_from_name,
)


def ctx(el_deg, cn0, system="G", iono=0.0, var_eph=0.0):
    el = np.deg2rad(np.atleast_1d(np.asarray(el_deg, dtype=float)))
    n = el.size
    return WeightingContext(
        el_rad=el,
        cn0_dbhz=np.full(n, cn0, dtype=float),
        system=np.full(n, system),
        iono_m=np.full(n, iono),
        var_eph_m2=np.full(n, var_eph),
    )


def test_rtklib_variance_matches_rtklib_trace_sigma():
    # RTKLIB EX 2.5.1 trace, HK 2019 first epoch, G02: el 40.2 deg, sig 3.083 m, var_eph 5.76 m^2, with a
    # broadcast iono delay of about 2.4 m. The budget term by term, with RTKLIB's a = b = 0.003 m x 300:
    el = np.deg2rad(40.2)
    iono = 2.39
    want = 0.81 + 0.81 / np.sin(el) + 0.09 + (0.5 * iono) ** 2 + (0.3 / (np.sin(el) + 0.1)) ** 2 + 5.76
    got = RtklibWeighting().variance_m2(ctx(40.2, 30.0, iono=iono, var_eph=5.76))[0]
    assert abs(got - want) < 1e-12
    assert abs(np.sqrt(got) - 3.083) < 0.01


def test_rtklib_efact_and_low_elevation_clamp():
    w = RtklibWeighting(include_eph=False, code_bias_m=0.0, iono_ratio=0.0, tropo_m=0.0)
    glo = w.variance_m2(ctx(90.0, 40.0, system="R"))[0]
    gps = w.variance_m2(ctx(90.0, 40.0, system="G"))[0]
    assert abs(glo / gps - 1.5**2) < 1e-12
    assert w.variance_m2(ctx(1.0, 40.0))[0] == pytest.approx(w.variance_m2(ctx(5.0, 40.0))[0])


def test_cn0_elevation_reference_values():
    w = Cn0ElevationWeighting()
    # At C/N0 = F = 10 dB-Hz the factor is A = 30 (times 1/sin^2 el); at C/N0 >= T = 50 it is 1.
    assert w.variance_m2(ctx(90.0, 10.0))[0] == pytest.approx(30.0, rel=1e-12)
    assert w.variance_m2(ctx(30.0, 10.0))[0] == pytest.approx(120.0, rel=1e-12)
    assert w.variance_m2(ctx(30.0, 55.0))[0] == 1.0
    # Worked value at 30 dB-Hz, 90 deg: 10^(20/30) * (((30 / 10^(40/30)) - 1) / -40 * -20 + 1)
    want = 10 ** (20 / 30) * (((30 / 10 ** (40 / 30)) - 1) / -40 * -20 + 1)
    assert w.variance_m2(ctx(90.0, 30.0))[0] == pytest.approx(want, rel=1e-12)
    # Monotone: weaker signals and lower satellites weigh less.
    v = w.variance_m2(ctx([60.0, 60.0], 0.0))
    assert v[0] == v[1]
    assert w.variance_m2(ctx(60.0, 25.0))[0] > w.variance_m2(ctx(60.0, 40.0))[0]
    assert w.variance_m2(ctx(20.0, 40.0))[0] > w.variance_m2(ctx(60.0, 40.0))[0]


def test_user_model_satisfies_protocol_and_names_resolve():
    class Flat:
        name = "flat"

        def variance_m2(self, c):
            return np.ones_like(c.el_rad)

    assert isinstance(Flat(), WeightingModel)
    assert weighting_from_name("rtklib").name == "rtklib"
    with pytest.raises(
        ConfigError, match="unknown weighting model 'foo'; choose one of rtklib, cn0-elevation"
    ):
        weighting_from_name("foo")
