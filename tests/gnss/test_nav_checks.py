"""Navigation record field checks: the fast screen of ``check_kepler_fields`` decides exactly as the checks
that name the failing field (it only saves building their messages)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skyfactor.gnss.nav_checks import (
    RecordError,
    _check_kepler_fields_one_by_one,
    _kepler_fields_pass,
    check_kepler_fields,
)

_SQRT_A = {"G": 5153.6, "E": 5440.6, "C": 5282.6, "J": 6493.0}
"""A sqrt(A) [sqrt(m)] each constellation's orbits allow."""


def _valid_record(sys: str) -> list[float]:
    """A Keplerian record (RINEX order) that passes every check of ``sys``."""
    d = [math.nan] * 31
    d[:22] = [1e-5, 1e-12, 0.0, 10.0, 10.0, 4e-9, 1.0, 1e-6, 0.01, 1e-6, _SQRT_A[sys], 1e5, 1e-7, 1.0, 1e-7,
              0.72 if sys == "J" else 0.96, 200.0, 1.0, -8e-9, 1e-10, 1.0, 2050.0]  # fmt: skip
    d[23], d[24], d[25], d[27] = 2.0, 0.0, -1e-8, 1e5
    d[26] = 10.0 if sys in ("G", "J") else 1e-9
    d[28] = 4.0 if sys in ("G", "J") else 1.0
    return d


def _full_passes(sys: str, d: list[float]) -> bool:
    try:
        _check_kepler_fields_one_by_one(sys, d)
    except RecordError:
        return False
    return True


@pytest.mark.parametrize("sys", ["G", "E", "C", "J"])
def test_the_screen_passes_exactly_the_records_the_named_checks_pass(sys: str) -> None:
    base = _valid_record(sys)
    assert _kepler_fields_pass(sys, base) and _full_passes(sys, base)
    rng = np.random.default_rng(1217)
    cases = []
    for k in range(31):  # every field blank, scaled far out, negated, made fractional, or jittered
        v = base[k] if math.isfinite(base[k]) else 1.0
        for new in (math.nan, v * 1e3, -v * 1e3, -v, v + 0.5, v * (1 + 1e-12), 0.0, 1e9, 0.9999e9):
            d = list(base)
            d[k] = new
            cases.append(d)
    for _ in range(300):  # several fields at once
        d = list(base)
        for k in rng.choice(31, size=3, replace=False).tolist():
            v = base[k] if math.isfinite(base[k]) else 1.0
            d[k] = float(v * rng.choice([-1e3, -1.0, 0.5, 1.0, 2.0, 1e3]))
        cases.append(d)
    verdicts = [(_kepler_fields_pass(sys, d), _full_passes(sys, d)) for d in cases]
    assert all(fast == full for fast, full in verdicts)
    n_pass = sum(full for _, full in verdicts)
    assert 0 < n_pass < len(cases)  # both outcomes exercised
    bad = next(d for d, (_, full) in zip(cases, verdicts, strict=True) if not full)
    with pytest.raises(RecordError, match=r"outside|not a whole number"):
        check_kepler_fields(sys, bad)  # the failing field is still named
