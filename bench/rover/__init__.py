"""bench/rover."""
