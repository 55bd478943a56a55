"""Meshcat views, recordings and plots."""
