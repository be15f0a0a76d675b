"""Tests of gse.ui."""
