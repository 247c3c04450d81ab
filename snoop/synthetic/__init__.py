"""Synthetic blocks with known truth, for tests and benchmarks."""
