"""scenarios/judging."""
