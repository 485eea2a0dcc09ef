"""Factor-consistency checks shared by the factor tests: zero error at truth, analytic vs numerical Jacobians."""

from __future__ import annotations

from typing import Any

import numpy as np
from gtsam.utils.numerical_derivative import numericalDerivative11


def _get(values: Any, key: int) -> tuple[np.ndarray, bool]:
    """The value under ``key`` as an array, and whether it is stored as a ``Point3``."""
    try:
        return np.asarray(values.atVector(key), dtype=np.float64), False
    except RuntimeError:
        return np.asarray(values.atPoint3(key), dtype=np.float64), True


def _with(values: Any, key: int, x: np.ndarray, point3: bool) -> Any:
    import gtsam

    out = gtsam.Values(values)
    out.erase(key)
    if point3:
        out.insertPoint3(key, x)
    else:
        out.insert(key, x)
    return out


def assert_zero_error(factor: Any, values: Any, atol: float = 1e-6) -> None:
    """The factor's unwhitened error at ``values`` (the true state) is zero within ``atol``."""
    err = factor.unwhitenedError(values)
    np.testing.assert_allclose(err, 0.0, atol=atol)


def assert_jacobians(factor: Any, values: Any, delta: float = 1.0, atol: float = 1e-7) -> None:
    """Analytic Jacobians of ``factor`` at ``values`` equal central differences (numericalDerivative11).

    Every key must hold a vector-space value (``Point3`` or ``Vector``). The analytic Jacobians come from the
    factor's linearisation, unwhitened with the noise model's sigmas (Gaussian noise models only). ``delta``
    is in the key's units (metres here: ECEF coordinates are ~1e7 m, so a small delta only measures round-off).
    """
    jf = factor.linearize(values)
    a_w, _ = jf.jacobian()
    sigmas = factor.noiseModel().sigmas()
    a = a_w * sigmas[:, None]
    col = 0
    for key in factor.keys():
        x0, point3 = _get(values, key)
        num = numericalDerivative11(
            lambda x, key=key, p3=point3: np.asarray(factor.unwhitenedError(_with(values, key, x, p3))),
            x0,
            delta,
        )
        np.testing.assert_allclose(a[:, col : col + x0.size], num, atol=atol, err_msg=f"key {key}")
        col += x0.size
    assert col == a.shape[1]
