"""Tests of scenarios.format."""
