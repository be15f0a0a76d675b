"""firmware_sim/scip."""
