"""NUTS for the generators: the reference method (slow, exact up to MCMC error)."""

from __future__ import annotations

import time
import warnings
from functools import partial
from typing import NamedTuple

import numpy as np

from ..errors import FallbackWarning

#: how numpyro runs the chains: in one vectorised program (default), one per device, or one after another
CHAIN_METHODS = ("vectorized", "parallel", "sequential")

__all__ = ["NUTSResult", "fit_nuts", "unconstrained_covariance", "unconstrained_draws", "variance_ratios", "CHAIN_METHODS",
           "chain_method_for"]


class NUTSResult(NamedTuple):
    draws: dict            # site -> (chains * draws, ...) numpy
    chains: int
    sample_stats: dict     # diverging, num_steps, accept_prob: (chains, draws)
    wall_s: float
    settings: dict
    mcmc: object           # the numpyro MCMC object (for arviz conversion); not saved


def fit_nuts(model, model_kwargs: dict, *, key, num_warmup: int = 300, num_samples: int = 300,
             num_chains: int = 2, max_tree_depth: int = 8, target_accept: float = 0.9,
             dense_mass: bool = False, init_params: dict | None = None, inverse_mass_matrix=None,
             adapt_mass_matrix: bool = True, chain_method: str = "vectorized", progress: bool = False) -> NUTSResult:
    """Run NUTS with ``num_chains`` chains (vectorised by default); return draws on the host.

    A fresh :class:`numpyro.infer.MCMC` is built for every run (SPEC §6) and the
    samples are moved to the host with ``jax.device_get`` before any further
    jitted work.  ``max_tree_depth`` bounds the cost of a step (BNN posteriors
    otherwise hit 1023 leapfrog steps, SPEC §6).  ``dense_mass`` adapts a dense
    mass matrix; ``init_params`` are unconstrained start values with a leading
    chain axis (default: a draw from the prior per chain).  ``inverse_mass_matrix`` is the
    starting value of the (adapted) inverse mass matrix, over the unconstrained sites flattened in
    sorted site-name order (:func:`unconstrained_covariance` makes one from draws); default identity.
    ``adapt_mass_matrix=False`` keeps it as the metric (only the step size is adapted in warm-up).
    ``chain_method`` (:data:`CHAIN_METHODS`): ``"vectorized"`` runs the chains as one program, so every
    iteration lasts as long as the longest chain's tree; ``"parallel"`` runs one chain per JAX device
    (on CPU, start the process with ``BAYES_SFC_CPU_DEVICES=N``, see :mod:`bayes_sfc.jaxconfig`), each at
    its own pace, but its memory grows with each iteration (on EmoDB's take model in float64, ~15 MB an
    iteration against ~1.4 MB vectorised; issue 10 notes), so it suits short runs only.  With fewer
    devices than chains, ``"parallel"`` falls back to ``"sequential"`` with a
    :class:`~bayes_sfc.errors.FallbackWarning`; ``settings["chain_method"]`` records what ran.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    from numpyro.infer import MCMC, NUTS, init_to_sample

    method = chain_method_for(chain_method, num_chains, jax.local_device_count())
    # numpyro's progress bar over parallel chains fails under jax.enable_x64 (its host callback returns an
    # int32 counter where an int64 is expected: "Incorrect output dtype for return value #0"); no bar then
    bar = progress and not (method == "parallel" and jax.numpy.asarray(0).dtype == jax.numpy.int64)

    # the model's arguments are bound into it (constants of the compiled program), not passed to ``run``, where
    # numpyro would trace them as arguments of its sampling loop: the same draws, a shorter compile, and on EmoDB's
    # take model (2 × (100 + 600), float64) 728 s against 774 s (issue 10 notes)
    kernel = NUTS(partial(model, **model_kwargs), max_tree_depth=max_tree_depth, target_accept_prob=target_accept,
                  init_strategy=init_to_sample, dense_mass=dense_mass, inverse_mass_matrix=inverse_mass_matrix,
                  adapt_mass_matrix=adapt_mass_matrix)
    mcmc = MCMC(kernel, num_warmup=num_warmup, num_samples=num_samples, num_chains=num_chains,
                chain_method=method, progress_bar=bar)
    t0 = time.perf_counter()
    mcmc.run(key, extra_fields=("diverging", "num_steps", "accept_prob"), init_params=init_params)
    samples = jax.device_get(mcmc.get_samples(group_by_chain=True))
    extra = jax.device_get(mcmc.get_extra_fields(group_by_chain=True))
    wall = time.perf_counter() - t0
    draws = {k: np.asarray(v).reshape((-1,) + np.asarray(v).shape[2:]) for k, v in samples.items()}
    stats = {k: np.asarray(v) for k, v in extra.items()}
    return NUTSResult(draws=draws, chains=num_chains, sample_stats=stats, wall_s=wall,
                      settings={"method": "nuts", "num_warmup": num_warmup, "num_samples": num_samples,
                                "num_chains": num_chains, "max_tree_depth": max_tree_depth,
                                "target_accept": target_accept, "dense_mass": dense_mass,
                                "init": "given" if init_params is not None else "prior",
                                "mass_init": "given" if inverse_mass_matrix is not None else "identity",
                                "mass_adapted": bool(adapt_mass_matrix), "chain_method": method}, mcmc=mcmc)


def chain_method_for(chain_method: str, num_chains: int, devices: int) -> str:
    """The chain method that will run: ``chain_method``, or ``"sequential"`` (with a
    :class:`~bayes_sfc.errors.FallbackWarning`) for ``"parallel"`` with fewer ``devices`` than chains.

    Examples
    --------
    >>> chain_method_for("parallel", 2, 2)
    'parallel'
    >>> chain_method_for("vectorized", 2, 1)
    'vectorized'
    """
    if chain_method not in CHAIN_METHODS:
        raise ValueError(f"chain_method must be one of {', '.join(CHAIN_METHODS)}, got {chain_method!r}")
    if chain_method == "parallel" and devices < num_chains:
        warnings.warn(f"{num_chains} parallel chains need {num_chains} JAX devices, {devices} found: the chains "
                      "run one after another (on CPU, set BAYES_SFC_CPU_DEVICES before the process starts)",
                      FallbackWarning, stacklevel=3)
        return "sequential"
    return chain_method


def unconstrained_draws(model, model_kwargs: dict, draws: dict, *, key) -> tuple[np.ndarray, list]:
    """``draws`` (site → (S, ...), constrained) in NUTS's unconstrained space: (S, columns) float64 and each
    column's site name.

    Each site is mapped by the inverse of its support's bijection (``biject_to``, read from one trace of
    ``model``) and flattened; the sites come in sorted name order, the order NUTS uses for its mass matrix.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp
    from numpyro import handlers
    from numpyro.distributions.transforms import biject_to

    tr = handlers.trace(handlers.seed(model, key)).get_trace(**model_kwargs)
    cols, names = [], []
    for name in sorted(draws):
        v = jnp.asarray(draws[name])
        u = np.asarray(biject_to(tr[name]["fn"].support).inv(v), np.float64).reshape(v.shape[0], -1)
        cols.append(u)
        names += [name] * u.shape[1]
    return np.concatenate(cols, axis=1), names


def variance_ratios(reference: np.ndarray, other: np.ndarray, names: list) -> dict:
    """Per site: median, smallest and largest of ``reference / other`` over its columns (variances per
    unconstrained coordinate, :func:`unconstrained_draws` order), and the number of columns.

    Examples
    --------
    >>> r = variance_ratios(np.array([2.0, 4.0, 1.0]), np.array([1.0, 1.0, 1.0]), ["a", "a", "b"])
    >>> r["a"]["median"], r["a"]["max"], r["b"]["n"]
    (3.0, 4.0, 1)
    """
    ratio = np.asarray(reference, float) / np.asarray(other, float)
    names = np.asarray(names)
    out = {}
    for site in sorted(set(names.tolist())):
        x = ratio[names == site]
        out[site] = {"n": int(x.size), "median": float(np.median(x)), "min": float(np.min(x)),
                     "max": float(np.max(x))}
    return out


def unconstrained_covariance(model, model_kwargs: dict, draws: dict, *, key, shrink: float = 0.1,
                             dense: bool = True, given: dict | None = None) -> np.ndarray:
    """Covariance of posterior ``draws`` (site → (S, ...), constrained) in NUTS's unconstrained space.

    The sites are mapped by the inverse of their support's bijection (``biject_to``, read from one
    trace of ``model``) and flattened in sorted site-name order, the order NUTS uses for its mass
    matrix.  ``shrink`` pulls the off-diagonal part toward 0 (``(1 − λ) S + λ diag S``), which keeps
    the matrix well conditioned when the draws are few.  Used to start NUTS's mass-matrix adaptation
    at an SVI fit's covariance instead of the identity, so the first warm-up window is not spent at
    the maximum tree depth.  ``dense=False``: the diagonal only.

    ``given`` (site → (S, ...) draws of the same joint draws): sites the sampler holds fixed; the covariance
    is then that of ``draws`` *given* them, the Gaussian conditional ``S_xx − S_xg S_gg⁻¹ S_gx`` (for a
    Gaussian guide, the covariance of the posterior NUTS samples when those sites are held at a value).
    """
    # one trace of the model for both sets of sites; each keeps its sorted site order among the columns
    allx, names = unconstrained_draws(model, model_kwargs, {**draws, **(given or {})}, key=key)
    X = allx[:, np.isin(names, list(draws))]
    if given:
        G = allx[:, np.isin(names, list(given))]
        p = X.shape[1]
        J = np.cov(np.concatenate([X, G], axis=1), rowvar=False)
        Sgg = J[p:, p:] + 1e-9 * np.trace(J[p:, p:]) / G.shape[1] * np.eye(G.shape[1])
        S = J[:p, :p] - J[:p, p:] @ np.linalg.solve(Sgg, J[p:, :p])
    else:
        S = np.cov(X, rowvar=False)
    d = np.diag(np.diag(S))
    out = (1.0 - shrink) * S + shrink * d if dense else np.diag(S)
    return out + 1e-6 * (np.eye(X.shape[1]) if dense else 1.0)
