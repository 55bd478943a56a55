"""Experiments: grasp trials in physics, benchmarks and their result tables."""
