"""Tests of scenarios.slip_research."""
