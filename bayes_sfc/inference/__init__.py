"""Inference helpers (SVI, NUTS, diagnostics), kept apart from the models."""
