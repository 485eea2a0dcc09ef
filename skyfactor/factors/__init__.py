"""skyfactor.factors."""
