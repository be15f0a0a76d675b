"""Tests of scenarios.reproduce."""
