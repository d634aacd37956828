"""bayes_sfc: Bayesian superposition of functional contours for expressive audio-visual prosody."""

__version__ = "0.1.0"

SCHEMA_VERSION = 1
