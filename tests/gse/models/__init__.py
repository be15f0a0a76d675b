"""Tests of gse.models."""
