"""skyfactor.gnss."""
