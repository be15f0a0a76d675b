"""Tests of gse.link."""
