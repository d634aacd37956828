"""Fitting the Bayesian generators: data → :class:`GeneratorPosterior` with diagnostics."""

from __future__ import annotations

import warnings
from functools import partial

import numpy as np

from ..jaxconfig import configure
from ..models.data import GeneratorData
from ..models.generators import Dims, GeneratorConfig, generator_model
from ..models.posterior import GeneratorPosterior

__all__ = ["model_kwargs", "fit_generators", "fit_model", "DiagnosticsWarning"]


class DiagnosticsWarning(UserWarning):
    """Raised (as a warning) when inference diagnostics look bad."""


def model_kwargs(data: GeneratorData) -> dict:
    configure()
    import jax.numpy as jnp

    return dict(X=jnp.asarray(data.X, jnp.float32), style_idx=jnp.asarray(data.style_idx),
                out_mask=jnp.asarray(data.out_mask), Y=jnp.asarray(data.Y, jnp.float32),
                M=jnp.asarray(data.M))


def fit_generators(data: GeneratorData, *, key, method: str = "svi", config: GeneratorConfig = GeneratorConfig(),
                   steps: int = 3000, lr: float = 0.01, num_draws: int = 400, num_warmup: int = 300,
                   num_samples: int = 300, num_chains: int = 2, max_tree_depth: int = 8,
                   progress: bool = False) -> tuple[GeneratorPosterior, object]:
    """Fit the generators by SVI (default) or NUTS.

    Returns
    -------
    posterior : GeneratorPosterior
    diagnostics : xarray.DataTree
        ELBO trace or NUTS sample stats, and predictive contour draws; the
        summary (also in ``posterior.inference["diagnostics"]``) is judged on
        predicted contours.  Bad diagnostics raise a :class:`DiagnosticsWarning`.
    """
    from ..inference.diagnostics import group_contours, nuts_diagnostics, svi_diagnostics, warnings_for

    dims = Dims(K=data.X.shape[0], S=len(data.styles), G=data.out_mask.shape[0], D=data.out_mask.shape[1],
                R=data.X.shape[2])
    model = partial(generator_model, n_styles=len(data.styles), config=config)
    kw = model_kwargs(data)
    if method == "svi":
        from .svi import fit_svi

        res = fit_svi(model, kw, key=key, steps=steps, lr=lr, num_draws=num_draws, progress=progress)
        draws = res.draws
        timing = {"compile_s": res.compile_s, "run_s": res.run_s}
        settings = res.settings
        contours = group_contours(draws, config, dims, data.style_idx)
        tree, summary = svi_diagnostics(res.losses, contours, data.out_mask)
    elif method == "nuts":
        from .nuts import fit_nuts

        res = fit_nuts(model, kw, key=key, num_warmup=num_warmup, num_samples=num_samples, num_chains=num_chains,
                       max_tree_depth=max_tree_depth, progress=progress)
        draws = res.draws
        timing = {"wall_s": res.wall_s}
        settings = res.settings
        contours = group_contours(draws, config, dims, data.style_idx)
        tree, summary = nuts_diagnostics(res, contours, data.out_mask)
    else:
        raise ValueError(f"unknown method {method!r} (svi or nuts)")
    warns = warnings_for(summary)
    for w in warns:
        warnings.warn(w, DiagnosticsWarning, stacklevel=2)
    keys = tuple((data.actors[a], data.styles[s]) for a, s in zip(data.actor_idx, data.style_idx))
    draws = {k: np.asarray(v, np.float32) for k, v in draws.items()}
    post = GeneratorPosterior(config=config, dims=dims, draws=draws, actors=data.actors, styles=data.styles,
                              groups=data.groups, group_keys=keys, scaler=data.scaler,
                              inference={"settings": settings, "timing": timing, "diagnostics": summary,
                                         "warnings": warns})
    return post, tree


def _jax_settings() -> dict:
    from ..jaxconfig import settings

    import jax

    return {**settings(), "jax_version": jax.__version__}


def fit_model(fs, *, seed: int = 0, method: str = "svi", groups=None, config: GeneratorConfig = GeneratorConfig(),
              steps: int = 3000, num_draws: int = 400, num_warmup: int = 300, num_samples: int = 300,
              max_tree_depth: int = 8, gv: bool = True, baseline: bool = True, baseline_steps: int = 3000,
              utterances=None, progress: bool = False, features_path=None, gv_warmup: int = 500,
              gv_samples: int = 500, inputs: str = "neutral", take_config=None, take_steps: int | None = None):
    # over 60 lines: a 25-line docstring for its keywords; each fit is one call (the take fit is _fit_take)
    """Fit everything ``bayes-sfc fit`` saves: generators, GV posterior, deterministic baseline.

    Parameters
    ----------
    fs : FeatureSet
    seed : int
        Seed of every random operation (split into one key per component).
    method : {"svi", "nuts"}
    groups : sequence of str, optional
        Feature groups (default melody, rhythm, energy).
    utterances : sequence of int, optional
        Train on these utterances only (default all).
    inputs : {"neutral", "ramps"}
        ``"neutral"`` (default) also fits the take model
        (:mod:`bayes_sfc.models.take`), whose generators read the neutral take
        being converted; conversions then draw the acoustic contours from it.
        ``"ramps"`` keeps the article's ramps-only generators alone.
    take_config : TakeConfig, optional
    take_steps : int, optional
        SVI steps of the take model (default ``steps``).

    Returns
    -------
    FittedModel
    """
    from ..seeds import check_seed, numpy_seed, subkeys

    seed = check_seed(seed)     # 0 … 2**32-1: larger seeds overflow PRNGKey
    configure()
    import jax

    from ..models.baseline import fit_baseline
    from ..models.data import available_groups, build_data
    from ..models.gv import fit_gv
    from ..models.store import FittedModel

    if inputs not in ("neutral", "ramps"):
        raise ValueError(f"inputs must be 'neutral' or 'ramps', got {inputs!r}")
    data = build_data(fs, utterances=utterances, groups=groups or available_groups(fs))
    # one split of the root: generators, GV posterior, baseline and take model each take their JAX subkey;
    # "blinks" gives emcee's integer seed (appended last: under JAX's partitionable threefry, the default,
    # the first four keys are those of split(key, 4), as before)
    keys = subkeys(jax.random.PRNGKey(seed), ("generators", "gv", "baseline", "take", "blinks"))
    k_gen, k_gv, k_base, k_take = keys["generators"], keys["gv"], keys["baseline"], keys["take"]
    post, tree = fit_generators(data, key=k_gen, method=method, config=config, steps=steps, num_draws=num_draws,
                                num_warmup=num_warmup, num_samples=num_samples, max_tree_depth=max_tree_depth,
                                progress=progress)
    gv_post = base = None
    meta = {"features": {"path": None if features_path is None else str(features_path),
                         "corpus": fs.meta.get("corpus"), "content_sha256": fs.content_hash(),
                         "n_utterances": len(fs.utterances) if utterances is None else len(utterances)},
            "ramps": fs.meta.get("ramps"), "registers_hz": fs.registers, "neutral_style": fs.neutral_style,
            "phone_means_s": fs.meta.get("phone_means_s", {}), "acoustic_settings": fs.meta.get("settings", {}),
            "seed": seed, "jax_settings": _jax_settings(),
            # what the model was fitted on, so that evaluation can score held-out sentences only
            "training": {"utterances": sorted(fs.utterances[k]["id"] for k in
                                              (range(len(fs.utterances)) if utterances is None else utterances)),
                         "sentences": sorted({fs.utterances[k]["sentence"] for k in
                                              (range(len(fs.utterances)) if utterances is None else utterances)})}}
    from ..models.process import take_to_take_sd

    # scale of the process draws of the ramps-only generators' variants (the take model needs none)
    meta["process"] = take_to_take_sd(fs, utterances)
    meta["inputs"] = inputs
    take = None
    if inputs == "neutral":
        take = _fit_take(fs, utterances, key=k_take, method=method, config=take_config,
                         steps=steps if take_steps is None else take_steps, num_draws=num_draws,
                         num_warmup=num_warmup, num_samples=num_samples, progress=progress, meta=meta)
    if gv:
        g = fit_gv(data, key=k_gv, num_warmup=gv_warmup, num_samples=gv_samples)
        gv_post = g.posterior
        meta["gv"] = {"settings": g.settings, "divergences": g.divergences, "rhat_mu_max": g.rhat_mu_max,
                      "ess_mu_min": g.ess_mu_min, "wall_s": g.wall_s}
        if g.divergences or (np.isfinite(g.rhat_mu_max) and g.rhat_mu_max > 1.05):
            warnings.warn(f"GV posterior: {g.divergences} divergences, worst r-hat {g.rhat_mu_max:.3f}",
                          DiagnosticsWarning, stacklevel=2)
    if baseline:
        base = fit_baseline(data, key=k_base, steps=baseline_steps, progress=progress)
        meta["baseline"] = {"config": base.config, "info": base.info}
    blinks, visual = None, None
    if "visual" in fs.meta:
        meta["visual"] = fs.meta["visual"]
        visual = {k: np.asarray(v) for k, v in fs.arrays.items() if k.startswith("nmf_")}
    if fs.blinks is not None:
        from ..models.blinks import fit_blink_posterior

        takes = blink_takes(fs, utterances)
        if takes:
            bf = fit_blink_posterior(takes, seed=numpy_seed(keys["blinks"]), pooling="style")
            blinks = bf.posterior
            meta["blinks"] = {"settings": bf.settings, "warnings": list(bf.warnings),
                              "acceptance": np.asarray(bf.acceptance).tolist(), "wall_s": bf.wall_s}
            for w in bf.warnings:
                warnings.warn(f"blink posterior: {w}", DiagnosticsWarning, stacklevel=2)
    return FittedModel(generators=post, gv=gv_post, baseline=base, meta=meta, diagnostics=tree, blinks=blinks,
                       visual=visual, take=take)


def _fit_take(fs, utterances, *, key, method, config, steps, num_draws, num_warmup, num_samples, progress, meta):
    """The take model of ``fs`` (None, recorded in ``meta["take"]`` with a warning, without paired takes)."""
    from ..errors import InputError
    from ..models.take import TakeConfig
    from ..models.take_data import build_take_data
    from .take_fit import fit_take

    try:
        td = build_take_data(fs, utterances=utterances)
    except InputError as e:
        meta["take"] = {"fitted": False, "reason": e.problem}
        warnings.warn(f"take model not fitted: {meta['take']['reason']}", DiagnosticsWarning, stacklevel=3)
        return None
    post, diag = fit_take(td, key=key, method=method, config=config or TakeConfig(), steps=steps,
                          num_draws=num_draws, num_warmup=num_warmup, num_samples=num_samples,
                          progress=progress, neutral_style=fs.neutral_style)
    meta["take"] = {"fitted": True, "n_takes": int(td.length.size), "dropped_no_neutral": list(td.dropped),
                    "final_loss": float(np.mean(diag["losses"][-100:])) if "losses" in diag else None}
    if method == "nuts" and (diag.get("divergences", 0) or diag.get("rhat_max", 1.0) > 1.01):
        warnings.warn(f"take model NUTS: {diag.get('divergences')} divergences, worst contour r-hat "
                      f"{diag.get('rhat_max', float('nan')):.3f}", DiagnosticsWarning, stacklevel=3)
    return post


def blink_takes(fs, utterances=None) -> list:
    """:class:`~bayes_sfc.models.blinks.BlinkTake` of every take with motion (of ``utterances``)."""
    from ..models.blinks import BlinkTake

    use = None if utterances is None else set(int(u) for u in utterances)
    ev = fs.blinks
    out = []
    for k, dur in ev.takes():
        if use is not None and k not in use:
            continue
        u = fs.utterances[k]
        out.append(BlinkTake(actor=u["actor"], style=u["style"], duration=dur, onsets=ev.onsets_of(k), id=u["id"]))
    return out
