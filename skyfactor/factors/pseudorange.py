"""Pseudorange factors for GTSAM, built on the one measurement equation.

Every factor here evaluates :func:`skyfactor.gnss.measurement.pseudorange_residual`, the same function WLS
uses, so a graph and WLS cannot disagree about the model. Keys: the receiver position is a ``gtsam.Point3``
(ECEF, m) under :func:`position_key`; the receiver clock of each constellation is a 1-vector in metres under
:func:`clock_key` (one per constellation present). The atmosphere and the variance are frozen inside a factor:
they are evaluated by the estimator at a linearisation point and passed in.

Speed: GTSAM calls a ``CustomFactor``'s Python callback once per factor and linearisation, and a per-factor
call of the (numpy) measurement equation costs more than the rest of the callback. The factors of one epoch
therefore share a :class:`PseudorangeBlock`, which evaluates the measurement equation for all of its
satellites in one vectorised call per receiver position and hands each factor its row.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..gnss.measurement import pseudorange_residual

if TYPE_CHECKING:
    import gtsam

__all__ = [
    "PseudorangeBlock",
    "clock_key",
    "nlos_pseudorange_factor",
    "position_key",
    "pseudorange_factor",
]

FloatArray = npt.NDArray[np.float64]

_CLOCK_SYMBOL = {"G": "g", "C": "c", "E": "e", "R": "r", "J": "j", "S": "s", "I": "i"}
_MINUS_ONE = np.array([[-1.0]])


def position_key(index: int = 0) -> int:
    """GTSAM key of the receiver position (``Point3``, ECEF m) of epoch/state ``index``: symbol ``x``."""
    import gtsam

    return int(gtsam.symbol("x", index))


def clock_key(system: str, index: int = 0) -> int:
    """GTSAM key of the receiver clock [m] (1-vector) of constellation ``system`` (RINEX letter) at ``index``."""
    import gtsam

    try:
        return int(gtsam.symbol(_CLOCK_SYMBOL[system], index))
    except KeyError:
        raise ConfigError(
            f"no clock key for constellation {system!r}; use one of {', '.join(_CLOCK_SYMBOL)}"
        ) from None


class PseudorangeBlock:
    """The frozen inputs of N pseudorange factors (typically one epoch) and a one-entry evaluation cache.

    ``r_i(p, b) = pr_i - (|p_sv,i - p| + omega_e (x_sv,i y - y_sv,i x) / c + b - c dt_sv,i + delay_i)``

    Arrays: ``pr_m`` (N,) pseudoranges already corrected for group delay (and for a reflection delay, for
    corrected-NLOS factors) [m]; ``p_sv_ecef_m`` (N, 3) satellites at transmission [m]; ``dt_sv_s`` (N,)
    satellite clocks [s]; ``delay_m`` (N,) ionosphere + troposphere, held fixed [m].

    :meth:`at` evaluates the measurement equation for all N rows at a receiver position, with the clock set to
    zero (the clock enters linearly with coefficient -1, so the factor subtracts its own clock), and keeps the
    last result: the N factors of an epoch, linearised at the same ``Values``, share one call.
    """

    __slots__ = ("_j", "_key", "_r0", "delay_m", "dt_sv_s", "p_sv_ecef_m", "pr_m")

    def __init__(
        self, pr_m: npt.ArrayLike, p_sv_ecef_m: npt.ArrayLike, dt_sv_s: npt.ArrayLike, delay_m: npt.ArrayLike
    ) -> None:
        self.pr_m = np.atleast_1d(np.asarray(pr_m, dtype=np.float64))
        n = self.pr_m.shape[0]
        self.p_sv_ecef_m = np.asarray(p_sv_ecef_m, dtype=np.float64).reshape(n, 3)
        self.dt_sv_s = _as_rows(dt_sv_s, n)
        self.delay_m = _as_rows(delay_m, n)
        self._key = b""
        self._r0 = np.zeros(n)
        self._j = np.zeros((n, 1, 3))

    def __len__(self) -> int:
        return int(self.pr_m.shape[0])

    def at(self, p_rx_ecef_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(r (N,), J (N, 1, 3))``: residuals with a zero receiver clock and position Jacobians at ``p``."""
        key = p_rx_ecef_m.tobytes()
        if key != self._key:
            self._update(p_rx_ecef_m, key)
        return self._r0, self._j

    def _update(self, p_rx_ecef_m: FloatArray, key: bytes) -> None:
        r, j = pseudorange_residual(self.pr_m, p_rx_ecef_m, 0.0, self.p_sv_ecef_m, self.dt_sv_s, self.delay_m)
        self._r0 = r
        self._j = j.reshape(-1, 1, 3)
        self._key = key

    def residual_m(self, p_rx_ecef_m: FloatArray, b_rx_m: npt.ArrayLike) -> FloatArray:
        """(N,) residuals at position ``p`` and per-row receiver clocks ``b_rx_m`` [m] (direct, uncached)."""
        r, _ = pseudorange_residual(
            self.pr_m, p_rx_ecef_m, b_rx_m, self.p_sv_ecef_m, self.dt_sv_s, self.delay_m
        )
        return r

    def factors(
        self, key_pos: int, keys_clk: Sequence[int], noise_models: Sequence[gtsam.noiseModel.Base]
    ) -> list[gtsam.CustomFactor]:
        """One ``CustomFactor`` per row: keys ``(key_pos, keys_clk[i])``, noise ``noise_models[i]``.

        Each factor's error is the unwhitened residual ``r_i`` (see the class docstring); Jacobians
        ``dr_i/dp = J_i`` (1x3, from the measurement equation) and ``dr_i/db = -1`` (1x1).
        """
        import gtsam

        n = len(self)
        if len(keys_clk) != n or len(noise_models) != n:
            raise ConfigError(
                f"pseudorange block of {n} rows got {len(keys_clk)} clock keys and {len(noise_models)} noise "
                "models; pass one of each per row"
            )
        return [
            gtsam.CustomFactor(
                noise_models[i], [key_pos, int(keys_clk[i])], _make_error(self, i, key_pos, kc)
            )
            for i, kc in enumerate(keys_clk)
        ]


def _as_rows(a: npt.ArrayLike, n: int) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    return arr if arr.shape == (n,) else np.broadcast_to(arr, (n,)).copy()


def _make_error(block: PseudorangeBlock, i: int, key_pos: int, key_clk: int) -> Any:
    """The callback of row ``i`` of ``block`` (kept minimal: it runs once per factor and linearisation)."""
    minus_one = _MINUS_ONE

    def error(_this: object, v: gtsam.Values, h: list[FloatArray] | None) -> FloatArray:
        p = v.atPoint3(key_pos)
        key = p.tobytes()
        if key != block._key:
            block._update(p, key)
        if h is not None:
            h[0] = block._j[i]
            h[1] = minus_one
        return np.array([block._r0[i] - v.atVector(key_clk)[0]])

    return error


def pseudorange_factor(
    key_pos: int,
    key_clk: int,
    pr_m: float,
    p_sv_ecef_m: npt.ArrayLike,
    dt_sv_s: float,
    delay_m: float,
    noise: gtsam.noiseModel.Base,
) -> gtsam.CustomFactor:
    """LOS pseudorange factor.

    ``r = pr - (|p_sv - p_rx| + omega_e (x_sv y_rx - y_sv x_rx) / c + b_rx - c dt_sv + delay)``

    Keys: ``key_pos`` receiver position (``Point3``, ECEF m), ``key_clk`` receiver clock of the satellite's
    constellation (1-vector, m). ``pr_m`` group-delay-corrected pseudorange [m]; ``p_sv_ecef_m`` satellite at
    transmission [m]; ``dt_sv_s`` satellite clock [s]; ``delay_m`` iono + tropo [m], frozen; ``noise`` a 1-D
    noise model (Gaussian sigma [m], or a ``noiseModel.Robust`` around one).
    """
    block = PseudorangeBlock([pr_m], np.asarray(p_sv_ecef_m).reshape(1, 3), [dt_sv_s], [delay_m])
    return block.factors(key_pos, [key_clk], [noise])[0]


def nlos_pseudorange_factor(
    key_pos: int,
    key_clk: int,
    pr_m: float,
    reflection_delay_m: float,
    p_sv_ecef_m: npt.ArrayLike,
    dt_sv_s: float,
    delay_m: float,
    noise: gtsam.noiseModel.Base,
) -> gtsam.CustomFactor:
    """Corrected-NLOS pseudorange factor.

    ``r = (pr - d_refl) - (|p_sv - p_rx| + omega_e (x_sv y_rx - y_sv x_rx) / c + b_rx - c dt_sv + delay)``

    The LOS model on the pseudorange minus the estimated reflection delay ``d_refl`` [m] (excess path of the
    reflected signal). ``noise`` should carry the inflated variance of
    :func:`skyfactor.factors.noise.nlos_variance_m2` (its sigma^2 = sigma_wls^2 + sigma_class^2 +
    sigma_reflector^2). Keys and other arguments as :func:`pseudorange_factor`.
    """
    return pseudorange_factor(
        key_pos, key_clk, pr_m - reflection_delay_m, p_sv_ecef_m, dt_sv_s, delay_m, noise
    )
