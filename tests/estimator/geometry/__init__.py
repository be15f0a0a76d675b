"""tests/estimator/geometry."""
