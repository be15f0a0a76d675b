"""Emulator tests: the leak check and the wall clock come from tests/conftest.py."""
