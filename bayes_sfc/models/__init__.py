"""Models: Bayesian contour generators, GV posterior, deterministic baseline."""
