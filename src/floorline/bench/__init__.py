"""Benchmarks: segmentation timing and table, planner timing, navigation, error map."""
