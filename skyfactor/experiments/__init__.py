"""skyfactor.experiments."""
