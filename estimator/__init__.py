"""Onboard software of the rover: drivers, attitude compensation, terrain reconstruction, slip estimation."""
