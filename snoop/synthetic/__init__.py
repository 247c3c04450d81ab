"""Synthetic blocks for tests and benchmarks."""
