"""Inference helpers (SVI, NUTS, diagnostics), kept apart from the models.

Importing this package does not touch JAX: call
:func:`bayes_sfc.jaxconfig.configure_jax` first (the CLI and the tests do; the
functions that run JAX code call it too).
"""
