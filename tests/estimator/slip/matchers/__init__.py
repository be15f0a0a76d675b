"""tests/estimator/slip/matchers."""
