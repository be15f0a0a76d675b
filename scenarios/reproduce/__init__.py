"""scenarios/reproduce."""
