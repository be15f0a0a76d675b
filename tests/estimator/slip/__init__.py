"""tests/estimator/slip."""
