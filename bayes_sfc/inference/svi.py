"""Stochastic variational inference for the generators (the fast default)."""

from __future__ import annotations

import time
from functools import partial
from typing import NamedTuple

import numpy as np

from ..progress import bar as _bar

__all__ = ["SVIResult", "fit_svi", "fit_svi_batched", "clear_compiled_loops"]


class SVIResult(NamedTuple):
    draws: dict            # site -> (S, ...) numpy
    losses: np.ndarray     # ELBO loss per step
    compile_s: float       # jit(svi.init) + tracing and compiling the step loop (a cached loop: the init alone)
    run_s: float
    settings: dict
    log_ratios: np.ndarray | None = None   # (log_ratio_draws,) log p(data, z) − log q(z) at guide draws z, or None


def fit_svi(model, model_kwargs: dict, *, key, steps: int = 4000, lr: float = 0.01, num_draws: int = 400,
            guide: str | tuple = "normal", init_scale: float = 0.05, progress: bool = False, lr_end: float | None = None,
            prior_model=None, init_values: dict | None = None, log_ratio_draws: int = 0) -> SVIResult:
    # over 60 lines: a 33-line docstring; the body (~25 lines) sets up or reuses the state and the step loop (_set_up), runs it (_run_chunks) and draws
    """Fit ``model`` with an autoguide and return posterior draws.

    Parameters
    ----------
    model : callable
        numpyro model.
    model_kwargs : dict
        Passed to the model (arrays as jnp).
    key : jax PRNG key
    steps, lr : int, float
        Adam steps (rounded up to whole chunks of 200, run by ``lax.scan``) and learning rate.
    num_draws : int
        Posterior draws kept from the guide.
    guide : {"normal", "lowrank"} or ("hybrid", sites)
        ``AutoNormal`` (mean-field), ``AutoLowRankMultivariateNormal``, or mean-field over ``sites`` and
        low-rank over the rest (:func:`make_guide`).
    lr_end : float, optional
        Learning rate at the last step: the rate decays exponentially from ``lr`` to ``lr_end``
        (``None``: constant ``lr``).
    prior_model : callable, optional
        ``model`` without its likelihood (the same latent sites, only their priors).  The guide's
        set-up and the initial state are then traced on it: the same state (the guide's initial
        values come from the priors either way), but the compiled initialisation no longer holds the
        likelihood and its gradient (numpyro checks both at the initial point; the update that
        follows evaluates them anyway).  On the take model this cut the first compile by half.  Such
        a model reads only the data's shapes, so a later fit of the same key (:func:`_loop_key`: the
        same models, options, start values and data shapes) reuses the guide and its compiled
        initialisation as well as the step loop: nothing is traced again (EmoDB's folds: ~0.9 s each).
        The initial state still comes from that fit's own key.
    init_values : dict, optional
        Constrained starting values of some sites; the others start at their prior median (of 15 draws).
        Giving the medians of the sites whose priors are drawn by rejection samplers (Beta, Gamma, LKJ)
        keeps those samplers out of the compiled initialisation: on the take model 14.5 s → 6 s.
    log_ratio_draws : int
        If positive, ``log_ratios`` holds ``log p(data, z) − log q(z)`` at that many fresh guide draws (a stream
        of its own: the fit is unchanged), for :func:`~bayes_sfc.inference.diagnostics.psis_check`.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    k_init, k_draw = jax.random.split(key)
    chunk = min(200, max(1, steps))
    t0 = time.perf_counter()
    # the data's arrays are arguments of the compiled loop, not constants baked into it, so JAX's persistent
    # cache serves any data set of the same shapes (the folds of a report, padded to one shape by
    # take_fit.shared_shape; a refit).  The compile itself takes as long either way (EmoDB fold: ~30 s)
    arrays, rebuild = split_arrays(model_kwargs)

    def loop_of(svi):
        def loop(st, arrs):
            kw = rebuild(arrs)
            return jax.lax.scan(lambda s, _: _guarded_update(svi, s, kw), st, None, length=chunk)
        return loop

    ckey = _loop_key(model, guide=guide, init_scale=init_scale, schedule=(lr, lr_end, steps), chunk=chunk,
                     prior_model=prior_model, init_values=init_values, model_kwargs=model_kwargs)
    svi, g, state, compiled = _set_up(model, model_kwargs, ckey=ckey, k_init=k_init, loop_of=loop_of, arrays=arrays,
                                      guide=guide, init_scale=init_scale, step_size=_schedule(lr, lr_end, steps),
                                      prior_model=prior_model, init_values=init_values)
    run_chunk = lambda st: compiled(st, arrays)     # noqa: E731
    compile_s = time.perf_counter() - t0

    t1 = time.perf_counter()
    state, losses, skipped = _run_chunks(run_chunk, state, n_chunks=int(np.ceil(steps / chunk)), chunk=chunk,
                                         progress=progress)
    params = svi.get_params(state)
    draws = g.sample_posterior(k_draw, params, sample_shape=(num_draws,))
    draws = {k: np.asarray(v) for k, v in jax.device_get(draws).items()}
    run_s = time.perf_counter() - t1
    ratios = _log_ratios(svi, params, model_kwargs, key=jax.random.fold_in(key, LOG_RATIO_STREAM), n=log_ratio_draws)
    return SVIResult(log_ratios=ratios, draws=draws, losses=losses, compile_s=compile_s, run_s=run_s,
                     settings={"method": "svi", "steps": steps, "lr": lr, "num_draws": num_draws,
                               "guide": guide, "init_scale": init_scale, "lr_end": lr_end,
                               "init_values": sorted(init_values or {}),
                               "skipped_steps": skipped})


#: folded into ``fit_svi``'s key for the draws of :func:`_log_ratios` (apart from the fit's own split)
LOG_RATIO_STREAM = 11


def _log_ratios(svi, params: dict, model_kwargs: dict, *, key, n: int, batch: int = 50) -> np.ndarray | None:
    """``n`` draws of ``log p(data, z) − log q(z)`` at fresh guide draws ``z`` (minus the one-particle ELBO
    loss of ``svi``'s objective at ``params``), ``batch`` at a time; None for ``n`` = 0."""
    # lazy: JAX loads at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    if n <= 0:
        return None
    keys = jax.random.split(key, n)
    one = lambda k: -svi.loss.loss(k, params, svi.model, svi.guide, **model_kwargs)   # noqa: E731
    return np.asarray(jax.device_get(jax.jit(lambda ks: jax.lax.map(one, ks, batch_size=batch))(keys)), np.float64)


def _set_up(model, model_kwargs: dict, *, ckey, k_init, loop_of, arrays, guide, init_scale: float, step_size,
            prior_model, init_values: dict | None):
    """(SVI object, guide, initial state from ``k_init``, compiled chunk of steps) of a :func:`fit_svi` fit: what
    :data:`_COMPILED_LOOPS` keeps under ``ckey`` (:func:`_loop_key`), else set up afresh and kept.
    ``loop_of(svi)`` is the chunk's function of (state, ``arrays``)."""
    # lazy: JAX loads at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    hit = None if ckey is None else _COMPILED_LOOPS.get(ckey)
    if hit is not None and hit.init is not None:
        # a likelihood-free prior model reads only the data's shapes: its guide, set up once, and its
        # compiled initialisation serve these data too (the initial state depends on the key alone)
        return hit.svi, hit.guide, hit.init(k_init), hit.loop
    svi, g, init = _svi_state(model, model_kwargs, guide=guide, init_scale=init_scale, step_size=step_size,
                              prior_model=prior_model, init_values=init_values)
    state = init(k_init)
    compiled = hit.loop if hit is not None else jax.jit(loop_of(svi)).lower(state, arrays).compile()
    if ckey is not None and hit is None:
        _remember(ckey, _Compiled(svi=svi, guide=g, init=init if prior_model is not None else None, loop=compiled))
    return svi, g, state, compiled


def _svi_state(model, model_kwargs: dict, *, guide, init_scale: float, step_size, prior_model,
               init_values: dict | None):
    """numpyro's ``SVI`` object, its guide and the jitted initialisation ``key -> state`` (:func:`fit_svi`'s options)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    # lazy: SortedTraceELBO subclasses numpyro's Trace_ELBO, so inference/elbo.py builds it on first access
    import jax
    from numpyro.infer import SVI
    from numpyro.optim import Adam

    from .elbo import SortedTraceELBO     # Trace_ELBO's sum order follows PYTHONHASHSEED

    g = make_guide(model if prior_model is None else prior_model, guide, init_scale=init_scale,
                   init_values=init_values)
    svi = SVI(model, g, Adam(step_size), SortedTraceELBO())
    if prior_model is None:
        return svi, g, jax.jit(lambda k: svi.init(k, **model_kwargs))
    # the same state from the likelihood-free model: its guide parameters, the optimiser's state and the
    # constraint map of the parameters (numpyro sets it in init) do not depend on the likelihood
    svi0 = SVI(prior_model, g, Adam(step_size), SortedTraceELBO())
    init = jax.jit(lambda k: svi0.init(k, **model_kwargs))

    def first(k):
        state = init(k)          # the guide is set up while this traces; numpyro then sets svi0.constrain_fn
        svi.constrain_fn = svi0.constrain_fn
        return state

    return svi, g, first


class _Compiled(NamedTuple):
    """What :func:`fit_svi` keeps of a fit for the next one of the same key (:func:`_loop_key`)."""

    svi: object          # numpyro SVI (its constrain_fn set)
    guide: object        # the autoguide, set up
    init: object         # jitted key -> initial state (a likelihood-free prior model only; else None)
    loop: object         # the compiled chunk of steps


#: compiled SVI step loops of this process (at most :data:`MAX_COMPILED_LOOPS`, the latest kept), with the
#: guide and initialisation of a likelihood-free prior model (:class:`_Compiled`), by :func:`_loop_key`.  Only what the compiled program depends on enters the key, so a hit runs exactly
#: the program a fresh compile would give (``tests/test_svi_options.py`` checks the bytes); the folds of a
#: report, padded to one shape, then trace and lower the loop once (EmoDB's take model: ~3 s a fold).
_COMPILED_LOOPS: dict = {}
MAX_COMPILED_LOOPS = 4


def _remember(ckey, compiled) -> None:
    _COMPILED_LOOPS[ckey] = compiled
    while len(_COMPILED_LOOPS) > MAX_COMPILED_LOOPS:
        _COMPILED_LOOPS.pop(next(iter(_COMPILED_LOOPS)))


def clear_compiled_loops() -> None:
    """Forget the compiled SVI loops of :func:`fit_svi` (the next fits trace and compile afresh)."""
    _COMPILED_LOOPS.clear()


def _model_key(fn):
    """A value key of a model function: a ``functools.partial``'s function and arguments, else the function."""
    if isinstance(fn, partial):
        return (_model_key(fn.func), fn.args, tuple(sorted(fn.keywords.items())))
    return fn


def _loop_key(model, *, guide, init_scale, schedule, chunk, prior_model, init_values, model_kwargs):
    """What :func:`fit_svi`'s compiled loop and set-up depend on: the model and guide, the optimiser's
    schedule, the start values (by value), the static leaves of the data (ints, strings) and the structure,
    shapes and dtypes of the data's arrays (they fix the SVI state's).  None where the model's arguments
    cannot be hashed (then nothing is cached)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    def layout(tree):
        leaves, treedef = jax.tree_util.tree_flatten(tree)
        return treedef, tuple((tuple(v.shape), str(v.dtype)) if hasattr(v, "shape") and hasattr(v, "dtype") else v
                              for v in leaves)

    starts = tuple((k, str(np.asarray(v).dtype), np.asarray(v).shape, np.asarray(v).tobytes())
                   for k, v in sorted((init_values or {}).items()))
    key = (_model_key(model), None if prior_model is None else _model_key(prior_model), guide, init_scale,
           schedule, chunk, starts, layout(model_kwargs))
    try:
        hash(key)
    except TypeError:
        return None
    return key


def split_arrays(tree):
    """``(arrays, rebuild)``: the array leaves of a pytree and a function putting them back among its other
    leaves (ints, strings: static, part of the compiled program)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    leaves, treedef = jax.tree_util.tree_flatten(tree)
    is_array = [hasattr(v, "shape") and hasattr(v, "dtype") for v in leaves]
    arrays = [v for v, a in zip(leaves, is_array) if a]
    static = [v for v, a in zip(leaves, is_array) if not a]

    def rebuild(arrs):
        it_a, it_s = iter(arrs), iter(static)
        return jax.tree_util.tree_unflatten(treedef, [next(it_a) if a else next(it_s) for a in is_array])

    return arrays, rebuild


def _run_chunks(run_chunk, state, *, n_chunks: int, chunk: int, progress: bool):
    """``n_chunks`` calls of the compiled ``chunk``-step loop: (state, losses, number of skipped steps)."""
    losses = np.empty(n_chunks * chunk)
    bar = _bar(total=n_chunks * chunk, desc="SVI", unit="step") if progress else None
    skipped = 0
    for c in range(n_chunks):
        state, (ls, ok) = run_chunk(state)
        losses[c * chunk:(c + 1) * chunk] = np.asarray(ls)
        skipped += int(np.sum(~np.asarray(ok)))
        if bar is not None:
            bar.update(chunk)
            bar.set_postfix(loss=f"{np.mean(losses[c * chunk:(c + 1) * chunk]):.1f}")
    if bar is not None:
        bar.close()
    return state, losses, skipped


def make_guide(model, guide, *, init_scale: float, init_values: dict | None = None):
    """The autoguide named by ``guide`` for ``model``, starting at ``init_values`` (else prior medians).

    ``"normal"``: ``AutoNormal`` (mean-field); ``"lowrank"``: ``AutoLowRankMultivariateNormal`` over every
    latent site; ``("hybrid", sites)``: mean-field over the sites named in ``sites`` (a name ending in ``*``
    matches every site it begins), low-rank multivariate normal over the others, in one ``AutoGuideList``.
    A hybrid guide puts the low-rank covariance where the posterior's correlations sit (the take model's
    global level and scale hierarchy) and leaves the many weakly coupled sites (its hidden layer, its
    Student-t weights) to cheap, fast-converging mean-field factors (:data:`~bayes_sfc.inference.take_fit.TAKE_GUIDE`).
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    from numpyro import handlers
    from numpyro.infer.autoguide import AutoGuideList, AutoLowRankMultivariateNormal, AutoNormal

    init = partial(_init_given, values=init_values or {})
    if guide == "normal":
        return AutoNormal(model, init_scale=init_scale, init_loc_fn=init)
    if guide == "lowrank":
        return AutoLowRankMultivariateNormal(model, init_scale=init_scale, init_loc_fn=init)
    if isinstance(guide, (tuple, list)) and len(guide) == 2 and guide[0] == "hybrid":
        patterns = tuple(guide[1])

        def named(site) -> bool:        # a latent site the patterns name
            name = site.get("name") if site.get("type") == "sample" else None
            return name is not None and any(name.startswith(p[:-1]) if p.endswith("*") else name == p for p in patterns)

        def unnamed(site) -> bool:      # a latent site they do not
            return site.get("type") == "sample" and not named(site)

        # each part sees the model with the other part's sites hidden
        g = AutoGuideList(model)
        g.append(AutoNormal(handlers.block(model, hide_fn=unnamed), init_scale=init_scale, init_loc_fn=init))
        g.append(AutoLowRankMultivariateNormal(handlers.block(model, hide_fn=named), init_scale=init_scale,
                                               init_loc_fn=init))
        return g
    raise ValueError(f"unknown guide {guide!r} (normal, lowrank, or ('hybrid', mean-field sites))")


def guide_text(guide) -> str:
    """A guide of :func:`make_guide` in words (for reports): ``"lowrank guide"``, or the hybrid's mean-field sites."""
    if isinstance(guide, (tuple, list)) and len(guide) == 2 and guide[0] == "hybrid":
        return f"low-rank guide, mean-field over {', '.join(guide[1])}"
    return f"{guide} guide"


def _init_given(site=None, values=None):
    """numpyro init strategy: ``values[name]`` for the sites it names, the prior median of 15 draws for the others."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    from numpyro.infer import init_to_median

    if site is None:
        return partial(_init_given, values=values)
    if site["type"] == "sample" and not site["is_observed"] and site["name"] in values:
        return values[site["name"]]
    return init_to_median(site, num_samples=15)


def _schedule(lr: float, lr_end: float | None, steps: int):
    """Adam's step size: ``lr``, or a callable decaying it exponentially to ``lr_end`` at step ``steps``."""
    if lr_end is None:
        return lr
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    rate = float(np.log(lr_end / lr)) / max(int(steps), 1)
    return lambda i: lr * jnp.exp(rate * jnp.minimum(i, steps))


def _guarded_update(svi, state, kwargs: dict):
    """One SVI step, skipped where its loss or new parameters are not finite: ``(state, (loss, ok))``.

    With Student-t rhythm weights, EmoDB with one actor in training gave a non-finite loss at 26 of 2000
    steps (the source not found: the weights clipped to [1e-3, 1e2] changed nothing; a Joseph-form Kalman
    update ran clean but only by another rounding path, at 3× the gradient's cost), and with ``update``
    the guide turned NaN there and stayed so.  A
    skipped step keeps the parameters and the optimiser state but advances the random key, so the next
    step draws anew.  Where every step is finite this is ``svi.update`` exactly (the same bytes).  Like
    numpyro's ``SVI.stable_update``, but it says which steps it skipped.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    new, loss = svi.update(state, **kwargs)
    ok = jnp.isfinite(loss)
    for leaf in jax.tree_util.tree_leaves(new.optim_state):
        if jnp.issubdtype(jnp.asarray(leaf).dtype, jnp.floating):
            ok = ok & jnp.all(jnp.isfinite(leaf))
    kept = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), new.optim_state, state.optim_state)
    return new._replace(optim_state=kept), (loss, ok)


def fit_svi_batched(model, make_kwargs, batched, *, keys, steps: int = 600, lr: float = 0.01, num_draws: int = 100,
                    guide: str | tuple = "lowrank", init_scale: float = 0.05, lr_end: float | None = None,
                    init_values: dict | None = None) -> list[dict]:
    """:func:`fit_svi` on several data sets of one shape at once (``jax.vmap`` over the data sets).

    ``batched`` is a pytree of arrays with a leading data-set axis, ``make_kwargs(one)`` turns one data
    set's slice into the model's keyword arguments, ``keys`` holds one PRNG key per data set.  One
    compiled program fits them all: for simulation-based calibration, where hundreds of refits of the
    same shape would otherwise each pay the per-operation overhead of a small model.  Returns one
    dict of numpy draws (site → (num_draws, ...)) per data set.  The same batch gives the same bytes;
    the same data set in a batch of another size agrees only to rounding (vectorised reductions).
    ``lr_end`` and ``init_values`` as in :func:`fit_svi`: with the same values a calibration check
    refits by the schedule and the given starting values of the fit it checks.  The sites that
    ``init_values`` leaves to the median of prior draws start where the guide's one eager prototype
    trace (``keys[0]``) puts them, for every data set of the batch; that is not exactly where
    :func:`fit_svi`'s compiled initialisation puts them, so a batch of one does not repeat its draws.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    # lazy: SortedTraceELBO subclasses numpyro's Trace_ELBO, so inference/elbo.py builds it on first access
    import jax
    from numpyro.infer import SVI
    from numpyro.optim import Adam

    from .elbo import SortedTraceELBO

    g = make_guide(model, guide, init_scale=init_scale, init_values=init_values)
    svi = SVI(model, g, Adam(_schedule(lr, lr_end, steps)), SortedTraceELBO())
    first = jax.tree_util.tree_map(lambda x: x[0], batched)
    svi.init(keys[0], **make_kwargs(first))          # the guide's prototype trace, once, unbatched
    split = jax.vmap(jax.random.split)(keys)
    state = jax.jit(jax.vmap(lambda k, b: svi.init(k, **make_kwargs(b))))(split[:, 0], batched)
    chunk = min(200, max(1, steps))

    def body(st, b):
        return jax.vmap(lambda s, bb: _guarded_update(svi, s, make_kwargs(bb)))(st, b)   # as in fit_svi

    run_chunk = jax.jit(lambda st, b: jax.lax.scan(lambda s, _: body(s, b), st, None, length=chunk))
    for _ in range(int(np.ceil(steps / chunk))):
        state, _ = run_chunk(state, batched)
    params = jax.vmap(svi.get_params)(state)
    draws = jax.jit(jax.vmap(lambda k, p: g.sample_posterior(k, p, sample_shape=(num_draws,))))(split[:, 1], params)
    draws = {k: np.asarray(v) for k, v in jax.device_get(draws).items()}
    n = int(np.asarray(keys).shape[0])
    return [{k: v[i] for k, v in draws.items()} for i in range(n)]
