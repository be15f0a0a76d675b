"""scenarios/format."""
