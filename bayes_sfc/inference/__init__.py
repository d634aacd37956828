"""Inference helpers (SVI, NUTS, diagnostics), kept apart from the models.

Importing this package applies bayes_sfc's JAX settings (:mod:`bayes_sfc.jaxconfig`).
"""

from ..jaxconfig import configure as _configure

_configure()
