"""Scan-line matchers (registered by name in estimator.slip.matching)."""
