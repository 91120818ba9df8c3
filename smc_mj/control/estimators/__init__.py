"""Uncertainty, disturbance and state estimators (numpy/scipy only)."""
