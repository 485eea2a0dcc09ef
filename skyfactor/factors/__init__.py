"""GTSAM factors of skyfactor: pseudorange (LOS and corrected NLOS) and the NLOS noise inflation.

Importing this package is cheap: gtsam is imported inside the functions that build factors.
"""

from .noise import NlosNoise, NlosNoiseSettings, candidate_delay_spread_m, nlos_variance_m2
from .pseudorange import (
    PseudorangeBlock,
    clock_key,
    nlos_pseudorange_factor,
    position_key,
    pseudorange_factor,
)

__all__ = [
    "NlosNoise",
    "NlosNoiseSettings",
    "PseudorangeBlock",
    "candidate_delay_spread_m",
    "clock_key",
    "nlos_pseudorange_factor",
    "nlos_variance_m2",
    "position_key",
    "pseudorange_factor",
]
