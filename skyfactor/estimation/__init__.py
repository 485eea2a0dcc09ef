"""skyfactor.estimation."""
