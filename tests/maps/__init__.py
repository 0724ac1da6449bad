"""Stored anti-backlash maps of the shipped robots, recomputed by tests/test_regression_maps.py."""
