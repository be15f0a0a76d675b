"""estimator/geometry."""
