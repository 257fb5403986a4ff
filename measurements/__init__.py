"""Observation models with partial derivatives and the tracking simulator (issue 3)."""
