"""NUTS for the generators: the reference method (slow, exact up to MCMC error)."""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

__all__ = ["NUTSResult", "fit_nuts"]


class NUTSResult(NamedTuple):
    draws: dict            # site -> (chains * draws, ...) numpy
    chains: int
    sample_stats: dict     # diverging, num_steps, accept_prob: (chains, draws)
    wall_s: float
    settings: dict
    mcmc: object           # the numpyro MCMC object (for arviz conversion); not saved


def fit_nuts(model, model_kwargs: dict, *, key, num_warmup: int = 300, num_samples: int = 300,
             num_chains: int = 2, max_tree_depth: int = 8, target_accept: float = 0.9,
             dense_mass: bool = False, init_params: dict | None = None, progress: bool = False) -> NUTSResult:
    """Run NUTS with ``num_chains`` vectorised chains; return draws on the host.

    A fresh :class:`numpyro.infer.MCMC` is built for every run (SPEC §6) and the
    samples are moved to the host with ``jax.device_get`` before any further
    jitted work.  ``max_tree_depth`` bounds the cost of a step (BNN posteriors
    otherwise hit 1023 leapfrog steps, SPEC §6).  ``dense_mass`` adapts a dense
    mass matrix; ``init_params`` are unconstrained start values with a leading
    chain axis (default: a draw from the prior per chain).
    """
    import jax
    from numpyro.infer import MCMC, NUTS, init_to_sample

    kernel = NUTS(model, max_tree_depth=max_tree_depth, target_accept_prob=target_accept,
                  init_strategy=init_to_sample, dense_mass=dense_mass)
    mcmc = MCMC(kernel, num_warmup=num_warmup, num_samples=num_samples, num_chains=num_chains,
                chain_method="vectorized", progress_bar=progress)
    t0 = time.perf_counter()
    mcmc.run(key, extra_fields=("diverging", "num_steps", "accept_prob"), init_params=init_params, **model_kwargs)
    samples = jax.device_get(mcmc.get_samples(group_by_chain=True))
    extra = jax.device_get(mcmc.get_extra_fields(group_by_chain=True))
    wall = time.perf_counter() - t0
    draws = {k: np.asarray(v).reshape((-1,) + np.asarray(v).shape[2:]) for k, v in samples.items()}
    stats = {k: np.asarray(v) for k, v in extra.items()}
    return NUTSResult(draws=draws, chains=num_chains, sample_stats=stats, wall_s=wall,
                      settings={"method": "nuts", "num_warmup": num_warmup, "num_samples": num_samples,
                                "num_chains": num_chains, "max_tree_depth": max_tree_depth,
                                "target_accept": target_accept, "dense_mass": dense_mass,
                                "init": "given" if init_params is not None else "prior"}, mcmc=mcmc)
