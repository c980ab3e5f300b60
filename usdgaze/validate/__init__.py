"""Validation of gaze layers, shot stages and usdgaze's JSON files against ``schemas/``."""
