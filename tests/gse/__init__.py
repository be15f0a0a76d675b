"""Tests of gse: models/, link/ and ui/ mirror the package; test_hil_live.py runs the tool against HIL."""
