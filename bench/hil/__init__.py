"""bench/hil."""
