"""Tests of scenarios.judging."""
