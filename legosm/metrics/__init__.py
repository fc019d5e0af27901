"""Metrics against ground truth: trajectory accuracy (ATE, drift, length)."""
