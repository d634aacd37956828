"""Models: Bayesian contour generators, GV posterior, deterministic baseline.

Importing this package applies bayes_sfc's JAX settings (:mod:`bayes_sfc.jaxconfig`)
before any submodule imports JAX.
"""

from ..jaxconfig import configure as _configure

_configure()
