"""firmware_sim/can."""
