"""tests/estimator/mapping."""
