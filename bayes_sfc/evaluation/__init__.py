"""Evaluation: held-out metrics, listeners, calibration and SBC, and the figures and tables of one evaluation.

The reports built on them live in :mod:`bayes_sfc.reports` (which imports this package, never the reverse).
"""
