"""tests/estimator/drivers."""
