"""tests/estimator/onboard."""
