"""Numerical studies that reproduce the paper's verification sections (run from ``rthm study ...``)."""
