"""Evaluation: held-out metrics, calibration, reports."""
