"""NUTS for the generators: the reference method (slow, exact up to MCMC error)."""

from __future__ import annotations

import time
import warnings
from functools import partial
from typing import NamedTuple

import numpy as np

from ..errors import FallbackWarning
from ..progress import bar

#: how the chains run: in one vectorised program (default), one per device, one after another (numpyro's three),
#: or one per thread (``"threads"``: :func:`fit_nuts`)
CHAIN_METHODS = ("vectorized", "parallel", "sequential", "threads")

__all__ = ["NUTSResult", "fit_nuts", "unconstrained_covariance", "unconstrained_draws", "variance_ratios", "CHAIN_METHODS",
           "chain_method_for"]


class NUTSResult(NamedTuple):
    draws: dict            # site -> (chains * draws, ...) numpy
    chains: int
    sample_stats: dict     # diverging, num_steps, accept_prob: (chains, draws)
    wall_s: float
    settings: dict
    mcmc: object           # the numpyro MCMC object (for arviz conversion; None for "threads"); not saved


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
    ``"threads"`` steps each chain in a thread of its own, through numpyro's functional NUTS compiled once
    (:func:`_chains_in_threads`): each at its own pace and on its own core, with no extra devices.
    """
    # lazy: JAX loads at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    method = chain_method_for(chain_method, num_chains, jax.local_device_count())
    # the model's arguments are bound into it (constants of the compiled program), not passed to ``run``, where
    # numpyro would trace them as arguments of its sampling loop: the same draws, a shorter compile, and on EmoDB's
    # take model (2 × (100 + 600), float64) 728 s against 774 s (issue 10 notes)
    bound = partial(model, **model_kwargs)
    options = dict(max_tree_depth=max_tree_depth, target_accept_prob=target_accept, dense_mass=dense_mass,
                   inverse_mass_matrix=inverse_mass_matrix, adapt_mass_matrix=adapt_mass_matrix)
    run = dict(key=key, num_warmup=num_warmup, num_samples=num_samples, num_chains=num_chains,
               init_params=init_params, progress=progress, kernel_options=options)
    t0 = time.perf_counter()
    if method == "threads":
        (samples, extra), mcmc = _chains_in_threads(bound, **run), None
    else:
        samples, extra, mcmc = _chains_by_numpyro(bound, method, **run)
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


#: the sampler statistics every run records, per chain and draw
EXTRA_FIELDS = ("diverging", "num_steps", "accept_prob")


def _chains_by_numpyro(model, method: str, *, key, num_warmup: int, num_samples: int, num_chains: int, init_params,
                       kernel_options: dict, progress: bool = False):
    """numpyro's :class:`~numpyro.infer.MCMC` over ``num_chains`` chains run by ``method`` (vectorized, parallel,
    sequential): (samples, sampler statistics) on the host with a leading chain axis, and the MCMC object."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    from numpyro.infer import MCMC, NUTS, init_to_sample

    # numpyro's progress bar over parallel chains fails under jax.enable_x64 (its host callback returns an
    # int32 counter where an int64 is expected: "Incorrect output dtype for return value #0"); no bar then
    shown = progress and not (method == "parallel" and jax.numpy.asarray(0).dtype == jax.numpy.int64)
    mcmc = MCMC(NUTS(model, init_strategy=init_to_sample, **kernel_options), num_warmup=num_warmup,
                num_samples=num_samples, num_chains=num_chains, chain_method=method, progress_bar=shown)
    mcmc.run(key, extra_fields=EXTRA_FIELDS, init_params=init_params)
    samples, extra = jax.device_get((mcmc.get_samples(group_by_chain=True), mcmc.get_extra_fields(group_by_chain=True)))
    return samples, extra, mcmc


def _chains_in_threads(model, *, key, num_warmup: int, num_samples: int, num_chains: int, init_params,
                       kernel_options: dict, progress: bool = False, chunk: int = 50):
    # over 60 lines: a 17-line docstring; the body is one compile, then one thread per chain stepping it
    """NUTS chains of ``model`` (arguments bound), each stepped in a thread of its own: (constrained samples, sampler
    statistics), on the host with a leading chain axis, as ``MCMC.get_samples(group_by_chain=True)`` gives them.

    numpyro's effect handlers keep one global stack, so tracing a model is not thread-safe (two ``MCMC.run``
    calls in two threads fail).  Here the main thread traces and compiles everything once, through numpyro's
    functional NUTS (:func:`numpyro.infer.util.initialize_model`, :func:`numpyro.infer.hmc.hmc`): the kernel's
    start and ``chunk`` iterations of its step.  The threads only run the compiled programs (JAX releases the
    GIL while one runs), so each chain goes at the pace of its own trees on its own core, with no extra JAX
    devices (``"parallel"`` needs them, and its memory grows).  Chain *c* starts at row *c* of
    ``init_params`` (unconstrained; default a prior draw of key *c*) with the *c*-th key of
    ``jax.random.split(key, num_chains)``.  ``kernel_options``: :func:`fit_nuts`'s step-size / mass-matrix /
    tree options, as :class:`numpyro.infer.NUTS` passes them to its kernel.  ``progress``: one bar over every
    chain's iterations.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    from concurrent.futures import ThreadPoolExecutor
    from threading import Lock

    import jax
    from numpyro.infer import init_to_sample
    from numpyro.infer.hmc import hmc
    from numpyro.infer.util import initialize_model

    keys = jax.random.split(key, num_chains)
    k_model = [jax.random.split(k) for k in keys]            # (kernel key, prior-draw key) per chain, as NUTS.init
    info, potential_fn, postprocess_fn, _ = initialize_model(k_model[0][1], model, init_strategy=init_to_sample,
                                                             dynamic_args=False)
    if init_params is None:
        starts = [info.z] + [initialize_model(k[1], model, init_strategy=init_to_sample)[0].z for k in k_model[1:]]
    else:
        starts = [jax.tree_util.tree_map(lambda v, c=c: v[c], init_params) for c in range(num_chains)]
    # in the caller's precision (float64 under jax.enable_x64), as the potential computes
    starts = [jax.tree_util.tree_map(lambda v: jax.numpy.asarray(v, jax.numpy.result_type(float)), z) for z in starts]
    opts = dict(kernel_options)
    if isinstance(opts.get("dense_mass"), bool):     # NUTS.init's structural form: every site in one block
        opts["dense_mass"] = [tuple(sorted(starts[0]))] if opts["dense_mass"] else []
    init_kernel, sample_kernel = hmc(potential_fn, algo="NUTS")

    def steps(state, n: int):
        def body(st, _):
            st = sample_kernel(st)
            return st, {"z": st.z, **{f: getattr(st, f) for f in EXTRA_FIELDS}}
        return jax.lax.scan(body, state, None, length=n)

    init_fn = jax.jit(lambda z, k: init_kernel(z, num_warmup=num_warmup, rng_key=k, **opts))
    start = init_fn.lower(starts[0], k_model[0][0]).compile()
    state = jax.eval_shape(init_fn, starts[0], k_model[0][0])      # the state's shapes, for the step's compile
    total = num_warmup + num_samples
    sizes = [min(chunk, total - i) for i in range(0, total, chunk)]
    compiled = {n: jax.jit(steps, static_argnums=1).lower(state, n).compile() for n in set(sizes)}
    shown, lock = bar(desc="NUTS (threads)", total=total * num_chains, unit="step", enabled=progress), Lock()

    def one(c: int):
        state, outs = start(starts[c], k_model[c][0]), []
        for n in sizes:
            state, out = compiled[n](state)
            outs.append(jax.device_get(out))
            with lock:
                shown.update(n)
        # the chain's iterations after warm-up, every field (and every site of z) concatenated over the chunks
        return jax.tree_util.tree_map(lambda *v: np.concatenate(v)[num_warmup:], *outs)

    with ThreadPoolExecutor(max_workers=num_chains) as pool:
        runs = list(pool.map(one, range(num_chains)))
    shown.close()
    constrain = jax.jit(jax.vmap(postprocess_fn))
    samples = [jax.device_get(constrain(r["z"])) for r in runs]
    stack = lambda rows: {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0]}    # noqa: E731
    return stack(samples), stack([{k: v for k, v in r.items() if k != "z"} for r in runs])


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
