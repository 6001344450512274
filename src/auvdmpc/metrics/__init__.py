"""Metrics computed from result Datasets (docs/metrics.md defines each one)."""
