"""Tests of the bench sensor models (bench/sensors)."""
