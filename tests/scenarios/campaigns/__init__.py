"""Tests of scenarios.campaigns."""
