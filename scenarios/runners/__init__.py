"""scenarios/runners."""
