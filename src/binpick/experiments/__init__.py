"""Experiments: episodes, benchmarks, statistics and result tables."""
