"""tests/estimator/protocols."""
