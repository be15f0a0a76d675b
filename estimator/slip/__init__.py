"""estimator/slip."""
