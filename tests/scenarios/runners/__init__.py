"""Tests of scenarios.runners."""
