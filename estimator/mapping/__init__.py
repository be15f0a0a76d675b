"""estimator/mapping."""
