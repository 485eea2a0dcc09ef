"""skyfactor: GNSS positioning in urban canyons with sky cameras, LiDAR and factor graphs.

Packages (imports point one way: ``gnss`` <- ``factors`` <- ``estimation``; ``gnss`` <- ``perception``;
``experiments`` imports everything and nothing imports ``experiments``):

- :mod:`skyfactor.gnss`: time, frames, RINEX I/O, ephemerides, atmosphere, weighting, epoch records.
- :mod:`skyfactor.factors`: custom GTSAM factors and their noise models.
- :mod:`skyfactor.perception`: fish-eye cameras, sky segmentation, visibility, LiDAR reflectors.
- :mod:`skyfactor.estimation`: WLS, RAIM/FDE, per-epoch and robust graphs, sliding window.
- :mod:`skyfactor.experiments`: datasets, pipeline, metrics, tables, plots, CLI, simulation.
"""

__version__ = "0.1.0"
