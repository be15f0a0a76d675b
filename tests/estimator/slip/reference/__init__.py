"""tests/estimator/slip/reference."""
