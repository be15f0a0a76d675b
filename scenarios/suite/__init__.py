"""Suites of scenario runs: ``--set`` overrides, suite files, parallel runs, suite.json, JUnit, provenance."""
