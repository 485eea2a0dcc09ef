"""skyfactor.perception."""
