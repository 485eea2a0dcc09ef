"""skyfactor.experiments.simulation."""
