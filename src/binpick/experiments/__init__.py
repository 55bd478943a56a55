"""Experiments: grasp trials in physics, clutter-removal rounds, statistics and result tables."""
