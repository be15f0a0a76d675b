"""bench/sensors."""
