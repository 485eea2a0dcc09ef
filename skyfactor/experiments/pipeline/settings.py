"""The pipeline's closed vocabularies and settings: the methods of ``skyfactor run`` and :class:`PipelineSettings`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any

from ...errors import ConfigError
from ...estimation.nlos import UncorrectedNlos
from ...estimation.solution import Estimator
from ...factors.noise import NlosNoiseSettings
from ...perception.classes import VisibilityMethod

if TYPE_CHECKING:
    from ...estimation.graph import RobustKernel
    from ...estimation.window import WindowSettings
    from ...estimation.wls import WlsSettings

__all__ = [
    "DEFAULT_METHODS",
    "NEEDS_CAMERA",
    "NEEDS_LIDAR",
    "RUN_METHODS",
    "USES_LIDAR",
    "PipelineSettings",
    "parse_methods",
]


RUN_METHODS: tuple[Estimator, ...] = (
    Estimator.WLS,
    Estimator.WLS_NE,
    Estimator.WLS_NC,
    Estimator.FG,
    Estimator.FG_NC,
    Estimator.FG_HUBER,
    Estimator.FG_DCS,
    Estimator.WLS_FDE,
    Estimator.WINDOW,
    Estimator.INS,
)
"""The estimators ``skyfactor run --methods`` knows (ARCHITECTURE.md method names), in report order."""

DEFAULT_METHODS: tuple[Estimator, ...] = (
    Estimator.WLS,
    Estimator.WLS_NE,
    Estimator.WLS_NC,
    Estimator.FG,
    Estimator.FG_NC,
    Estimator.FG_HUBER,
    Estimator.FG_DCS,
    Estimator.WLS_FDE,
)
"""Methods run when ``--methods`` is not given (``window`` only on request)."""

NEEDS_CAMERA = frozenset({Estimator.WLS_NE, Estimator.WLS_NC, Estimator.FG_NC})
"""Methods that do not apply without the camera's classes."""
NEEDS_LIDAR = frozenset({Estimator.WLS_NC, Estimator.FG_NC})
"""Methods that do not apply without the LiDAR's reflection delays."""
USES_LIDAR = NEEDS_LIDAR | {Estimator.WINDOW}
"""Methods for which the perception stage estimates LiDAR delays (``window`` uses them when there are some)."""


def parse_methods(text: str | Sequence[str]) -> tuple[Estimator, ...]:
    """Methods from ``"wls,fg"`` or a list, in the given order without duplicates; ``all`` = every method."""
    items = [s.strip() for s in (text.split(",") if isinstance(text, str) else text) if s.strip()]
    if items == ["all"]:
        return RUN_METHODS
    out: list[Estimator] = []
    for s in items:
        if s not in RUN_METHODS:
            raise ConfigError(
                f"unknown method {s!r}; choose from {', '.join(m.value for m in RUN_METHODS)} (or 'all')"
            )
        m = Estimator(s)
        if m not in out:
            out.append(m)
    if not out:
        raise ConfigError("no method given; e.g. --methods wls,fg")
    return tuple(out)


def _fg_nc_kernel_default() -> RobustKernel:
    from ...estimation.graph import RobustKernel

    return RobustKernel.HUBER


def _as_enum(name: str, enum: type[Enum], value: Any) -> Any:
    """``value`` as a member of ``enum`` (members pass, their values are converted), else a ConfigError."""
    if isinstance(value, enum):
        return value
    try:
        return enum(value)
    except ValueError:
        choices = ", ".join(str(m.value) for m in enum)
        raise ConfigError(f"{name} must be one of {choices}, got {value!r}") from None


@dataclass(frozen=True)
class PipelineSettings:
    """Settings of :func:`~skyfactor.experiments.pipeline.run_dataset`.

    The closed choices are enums; their string values are accepted too (``visibility_method="paper"``) and
    converted, so ``config.json`` and the command line can give them as text.
    """

    methods: tuple[Estimator, ...] = DEFAULT_METHODS
    """Methods to run, in report order."""
    wls: WlsSettings | None = None
    """Measurement model and validity rules shared by all methods (None: RTKLIB's defaults with the dataset's
    systems, exactly what ``skyfactor spp --systems ...`` uses)."""
    visibility_method: VisibilityMethod = VisibilityMethod.DEFAULT
    """Classification rule of :func:`skyfactor.perception.visibility.classify_satellites`."""
    foliage: bool = True
    """The camera calls FOLIAGE (through a canopy, used as LOS with inflated noise); False: NLOS, as before."""
    nc_uncorrected: UncorrectedNlos = UncorrectedNlos.EXCLUDE_IF_REDUNDANT
    """``wls-nc`` with an NLOS satellite without a reflector: kept uncorrected, excluded, or (the default)
    excluded where its epoch keeps two degrees of freedom without it and kept elsewhere
    (:func:`skyfactor.estimation.nlos.exclusion_keeping_redundancy`; the rule is the paper's argument against
    wls-ne, not a fitted threshold). Measured on simulated canyons with the issue-14 error budget, wls-nc mean
    2D / wls's: keep 0.84 / 0.94 (fresh seeds 7301 regular / 7401 irregular, 300 epochs), exclude 0.69 / 0.48
    there but 0.47 / 2.84 on the demo's seeds 2020 / 2021 (zero-redundancy fixes 400-740 m off), this
    default 0.58 / 0.50 on the fresh seeds and 0.51 / 0.82 on the demo's."""
    align_heading: bool = True
    """Remove the AHRS heading bias before the camera and LiDAR use the heading: with a camera by the heading
    that best puts the strong signals in the sky (:mod:`skyfactor.perception.heading`), else against the
    Doppler course (:func:`skyfactor.estimation.velocity.align_heading`)."""
    window_refined_heading: bool = True
    """``window`` uses the refined AHRS heading (and its sigma) where the refinement found one."""
    fg_nc_kernel: RobustKernel = field(default_factory=_fg_nc_kernel_default)
    """Robust kernel of ``fg-nc``'s factors. Huber by default: a corrected NLOS pseudorange whose reflector was
    the wrong one (a two-bounce path taken for a single one) is off by tens of metres with a small sigma;
    measured on fresh canyon recordings, Huber brought fg-nc from 0.24-0.70 to 0.22-0.40 of wls's mean
    error."""
    uncorrected_nlos_sigma_m: float = 30.0
    """``fg-nc``: standard deviation added to an NLOS pseudorange without a reflector [m]."""
    nlos_noise: NlosNoiseSettings = field(default_factory=NlosNoiseSettings)
    """Noise inflation of corrected-NLOS pseudoranges (``fg-nc``, and ``window`` unless :attr:`window` is
    given)."""
    sky_image_samples: int = 4
    """Epochs whose sky image is kept for the result folder's sky-image plots."""
    progress: bool = True
    """Show progress bars on stderr (long runs only)."""
    window: WindowSettings | None = None
    """Settings of ``window`` (None: :class:`~skyfactor.estimation.window.WindowSettings`' tuned defaults, see
    :func:`~skyfactor.experiments.pipeline.window_settings`). Its measurement model's systems are always the
    dataset's."""
    heading_noise_default_deg: float = 3.0
    """AHRS heading noise assumed when the dataset gives no ``[imu] heading_noise_deg`` [deg]."""
    heading_bias_allowance_deg: float = 3.0
    """Added in quadrature to the heading noise for the AHRS bias and the vehicle's side slip, both of which
    ``heading_noise_deg`` leaves out [deg] (the simulator draws a bias of +-3 deg)."""

    def __post_init__(self) -> None:
        from ...estimation.graph import RobustKernel

        for name, enum in (
            ("visibility_method", VisibilityMethod),
            ("nc_uncorrected", UncorrectedNlos),
            ("fg_nc_kernel", RobustKernel),
        ):
            object.__setattr__(self, name, _as_enum(name, enum, getattr(self, name)))
        object.__setattr__(self, "methods", tuple(_as_enum("methods", Estimator, m) for m in self.methods))
        unknown = [m.value for m in self.methods if m not in RUN_METHODS]
        if unknown:
            choices = ", ".join(m.value for m in RUN_METHODS)
            raise ConfigError(f"methods must be among {choices}, got {', '.join(unknown)}")
        if not self.uncorrected_nlos_sigma_m >= 0.0:
            raise ConfigError(f"uncorrected_nlos_sigma_m must be >= 0 m, got {self.uncorrected_nlos_sigma_m}")
        for name in ("heading_noise_default_deg", "heading_bias_allowance_deg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"{name} must be a finite number >= 0 deg, got {v}")
        if self.heading_noise_default_deg == 0.0 and self.heading_bias_allowance_deg == 0.0:
            raise ConfigError(
                "heading_noise_default_deg and heading_bias_allowance_deg are both 0: the heading sigma "
                "would be 0; give at least one a positive value"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (for ``config.json``)."""
        return {
            "methods": [m.value for m in self.methods],
            "visibility_method": self.visibility_method.value,
            "foliage": self.foliage,
            "nc_uncorrected": self.nc_uncorrected.value,
            "uncorrected_nlos_sigma_m": self.uncorrected_nlos_sigma_m,
            "fg_nc_kernel": self.fg_nc_kernel.value,
            "nlos_noise": self.nlos_noise,
            "window_refined_heading": self.window_refined_heading,
            "align_heading": self.align_heading,
            "sky_image_samples": self.sky_image_samples,
            "window": self.window,
            "heading_noise_default_deg": self.heading_noise_default_deg,
            "heading_bias_allowance_deg": self.heading_bias_allowance_deg,
        }
