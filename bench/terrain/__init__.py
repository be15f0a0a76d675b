"""bench/terrain."""
