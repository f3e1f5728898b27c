"""Placeholder package: see README.md for the issue that fills it."""
