"""Tests of scenarios.cli."""
