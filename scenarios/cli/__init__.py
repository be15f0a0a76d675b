"""scenarios/cli."""
