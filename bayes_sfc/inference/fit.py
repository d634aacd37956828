"""Fitting the Bayesian generators: data → :class:`GeneratorPosterior` with diagnostics."""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from functools import partial
from typing import ClassVar

import numpy as np

from ..errors import InputError
from ..inference.diagnostics import group_contours, nuts_diagnostics, svi_diagnostics, warnings_for
from ..jaxconfig import configure, settings
from ..models.baseline import fit_baseline
from ..models.blinks import BlinkTake, fit_blink_posterior
from ..models.data import GeneratorData, available_groups, build_data
from ..models.generators import Dims, GeneratorConfig, generator_model
from ..models.gv import fit_gv
from ..models.posterior import GeneratorPosterior
from ..models.process import take_to_take_sd
from ..models.store import FittedModel
from ..models.take import TakeConfig
from ..models.take import ACOUSTIC, VOICE
from ..models.take_data import build_take_data, has_voice_quality
from ..seeds import check_seed, numpy_seed, subkeys
from .nuts import fit_nuts
from .svi import fit_svi
from .take_fit import TAKE_STEPS, fit_take, take_shape

__all__ = ["model_kwargs", "fit_generators", "FitConfig", "fit_model", "DiagnosticsWarning"]


class DiagnosticsWarning(UserWarning):
    """Raised (as a warning) when inference diagnostics look bad."""


def model_kwargs(data: GeneratorData) -> dict:
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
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
    dims = Dims(K=data.X.shape[0], S=len(data.styles), G=data.out_mask.shape[0], D=data.out_mask.shape[1],
                R=data.X.shape[2])
    model = partial(generator_model, n_styles=len(data.styles), config=config)
    kw = model_kwargs(data)
    if method == "svi":
        res = fit_svi(model, kw, key=key, steps=steps, lr=lr, num_draws=num_draws, progress=progress)
        draws = res.draws
        timing = {"compile_s": res.compile_s, "run_s": res.run_s}
        settings = res.settings
        contours = group_contours(draws, config, dims, data.style_idx)
        tree, summary = svi_diagnostics(res.losses, contours, data.out_mask)
    elif method == "nuts":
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
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    return {**settings(), "jax_version": jax.__version__}


@dataclass(frozen=True)
class FitConfig:
    """What :func:`fit_model` fits and how (every option but the data, the seed and the output).

    Attributes
    ----------
    method : {"svi", "nuts"}
        Inference of the generators and the take model.
    generator : GeneratorConfig
        The ramps-only generators (hidden units, prior).
    steps, num_draws : int
        SVI steps and posterior draws kept.
    num_warmup, num_samples, max_tree_depth : int
        NUTS settings (``method="nuts"``).
    gv, baseline : bool
        Also fit the GV posterior / the deterministic baseline.
    baseline_steps, gv_warmup, gv_samples : int
        Their optimiser steps and NUTS draws.
    inputs : {"neutral", "ramps"}
        ``"neutral"`` (default) also fits the take model
        (:mod:`bayes_sfc.models.take`), whose generators read the neutral take
        being converted; conversions then draw the acoustic contours from it.
        ``"ramps"`` keeps the article's ramps-only generators alone.
    take : TakeConfig, optional
        The take model's configuration (default ``TakeConfig()``).
    take_steps : int, optional
        SVI steps of the take model (default :data:`~bayes_sfc.inference.take_fit.TAKE_STEPS`, with its
        decaying step size; ``steps`` is the ramps-only generators').

    Examples
    --------
    >>> FitConfig(steps=500).steps
    500
    >>> FitConfig(inputs="other").checked()
    Traceback (most recent call last):
    ...
    ValueError: inputs must be 'neutral' or 'ramps', got 'other'
    """

    method: str = "svi"
    generator: GeneratorConfig = GeneratorConfig()
    steps: int = 3000
    num_draws: int = 400
    num_warmup: int = 300
    num_samples: int = 300
    max_tree_depth: int = 8
    gv: bool = True
    baseline: bool = True
    baseline_steps: int = 3000
    gv_warmup: int = 500
    gv_samples: int = 500
    inputs: str = "neutral"
    take: object = None
    take_steps: int | None = None

    #: keyword names :func:`fit_model` took before this class, mapped to its fields
    LEGACY: ClassVar[dict] = {"config": "generator", "take_config": "take"}

    def checked(self) -> "FitConfig":
        """This configuration, or ValueError for an unknown method or inputs."""
        if self.method not in ("svi", "nuts"):
            raise ValueError(f"unknown method {self.method!r} (svi or nuts)")
        if self.inputs not in ("neutral", "ramps"):
            raise ValueError(f"inputs must be 'neutral' or 'ramps', got {self.inputs!r}")
        return self

    def with_options(self, **options) -> "FitConfig":
        """A copy with ``options`` (field names, or the legacy keywords of :data:`LEGACY`) replaced."""
        fields = {f.name for f in dataclasses.fields(self)}
        renamed = {self.LEGACY.get(k, k): v for k, v in options.items()}
        unknown = sorted(k for k in renamed if k not in fields)
        if unknown:
            raise TypeError(f"fit_model() got unexpected keyword argument(s) {', '.join(map(repr, unknown))}")
        return dataclasses.replace(self, **renamed)


def fit_model(fs, *, seed: int = 0, fit: FitConfig | None = None, utterances=None, groups=None,
              progress: bool = False, features_path=None, **options):
    # over 60 lines: a 32-line docstring; the body (~35 lines) is one named fit per component (_fit_take, _fit_gv, _fit_blinks)
    """Fit everything ``bayes-sfc fit`` saves: generators, GV posterior, deterministic baseline,
    take model and blink posterior.

    Parameters
    ----------
    fs : FeatureSet
    seed : int
        Seed of every random operation (split into one named key per component).
    fit : FitConfig, optional
        What to fit and how (default ``FitConfig()``).
    utterances : sequence of int, optional
        Train on these utterances only (default all).
    groups : sequence of str, optional
        Feature groups (default melody, rhythm, energy).
    progress : bool
        Progress bars.
    features_path : path, optional
        Recorded in the model's metadata.
    **options
        :class:`FitConfig` fields overriding ``fit`` (e.g. ``steps=500``); the earlier keywords
        ``config`` (the :class:`GeneratorConfig`) and ``take_config`` still work.

    Returns
    -------
    FittedModel

    Examples
    --------
    >>> model = fit_model(fs, seed=0, fit=FitConfig(steps=500, baseline=False))   # doctest: +SKIP
    """
    seed = check_seed(seed)     # 0 … 2**32-1: larger seeds overflow PRNGKey
    fit = (fit or FitConfig()).with_options(**options).checked()
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    data = build_data(fs, utterances=utterances, groups=groups or available_groups(fs))
    # one split of the root: generators, GV posterior, baseline and take model each take their JAX subkey;
    # "blinks" gives emcee's integer seed (appended last: under JAX's partitionable threefry, the default,
    # the first four keys are those of split(key, 4), as before)
    keys = subkeys(jax.random.PRNGKey(seed), ("generators", "gv", "baseline", "take", "blinks"))
    post, tree = fit_generators(data, key=keys["generators"], method=fit.method, config=fit.generator,
                                steps=fit.steps, num_draws=fit.num_draws, num_warmup=fit.num_warmup,
                                num_samples=fit.num_samples, max_tree_depth=fit.max_tree_depth, progress=progress)
    meta = _training_meta(fs, utterances, seed=seed, features_path=features_path)
    meta["inputs"] = fit.inputs
    take = take_voice = None
    if fit.inputs == "neutral":
        opts = dict(method=fit.method, steps=TAKE_STEPS if fit.take_steps is None else fit.take_steps,
                    num_draws=fit.num_draws, num_warmup=fit.num_warmup, num_samples=fit.num_samples,
                    progress=progress, meta=meta)
        take = _fit_take(fs, utterances, key=keys["take"], config=fit.take, **opts)
        if has_voice_quality(fs):
            # the voice-quality groups: the same model (hierarchy, inputs, variance components) on their own
            # outputs; the groups are independent given their parameters, so fitting them apart is exact
            take_voice = _fit_take(fs, utterances, key=jax.random.fold_in(keys["take"], VOICE_STREAM),
                                   config=voice_config(fit.take), layout="voice", **opts)
    gv_post = _fit_gv(data, key=keys["gv"], fit=fit, meta=meta) if fit.gv else None
    base = None
    if fit.baseline:
        base = fit_baseline(data, key=keys["baseline"], steps=fit.baseline_steps, progress=progress)
        meta["baseline"] = {"config": base.config, "info": base.info}
    visual = None
    if "visual" in fs.meta:
        meta["visual"] = fs.meta["visual"]
        visual = {k: np.asarray(v) for k, v in fs.arrays.items() if k.startswith("nmf_")}
    blinks = _fit_blinks(fs, utterances, seed=numpy_seed(keys["blinks"]), meta=meta)
    return FittedModel(generators=post, gv=gv_post, baseline=base, meta=meta, diagnostics=tree, blinks=blinks,
                       visual=visual, take=take, take_voice=take_voice)


def _training_meta(fs, utterances, *, seed: int, features_path) -> dict:
    """The model metadata that describes the training data: features, settings, seed, what was fitted on."""
    used = range(len(fs.utterances)) if utterances is None else utterances
    meta = {"features": {"path": None if features_path is None else str(features_path),
                         "corpus": fs.meta.get("corpus"), "content_sha256": fs.content_hash(),
                         "n_utterances": len(fs.utterances) if utterances is None else len(utterances)},
            "ramps": fs.meta.get("ramps"), "registers_hz": fs.registers, "neutral_style": fs.neutral_style,
            "phone_means_s": fs.meta.get("phone_means_s", {}), "acoustic_settings": fs.meta.get("settings", {}),
            "seed": seed, "jax_settings": _jax_settings(),
            # what the model was fitted on, so that evaluation can score held-out sentences only
            "training": {"utterances": sorted(fs.utterances[k]["id"] for k in used),
                         "sentences": sorted({fs.utterances[k]["sentence"] for k in used})}}
    # scale of the process draws of the ramps-only generators' variants (the take model needs none)
    meta["process"] = take_to_take_sd(fs, utterances)
    return meta


def _fit_gv(data, *, key, fit: FitConfig, meta: dict):
    """The GV posterior (its NUTS diagnostics in ``meta["gv"]``, a warning when they look bad)."""
    g = fit_gv(data, key=key, num_warmup=fit.gv_warmup, num_samples=fit.gv_samples)
    meta["gv"] = {"settings": g.settings, "divergences": g.divergences, "rhat_mu_max": g.rhat_mu_max,
                  "ess_mu_min": g.ess_mu_min, "wall_s": g.wall_s}
    if g.divergences or (np.isfinite(g.rhat_mu_max) and g.rhat_mu_max > 1.05):
        warnings.warn(f"GV posterior: {g.divergences} divergences, worst r-hat {g.rhat_mu_max:.3f}",
                      DiagnosticsWarning, stacklevel=3)
    return g.posterior


def _fit_blinks(fs, utterances, *, seed: int, meta: dict):
    """The blink posterior of the takes with motion (None without any; settings in ``meta["blinks"]``);
    ``seed`` is emcee's (derived from the root key's ``"blinks"`` subkey)."""
    if fs.blinks is None:
        return None

    takes = blink_takes(fs, utterances)
    if not takes:
        return None
    bf = fit_blink_posterior(takes, seed=seed, pooling="style")
    meta["blinks"] = {"settings": bf.settings, "warnings": list(bf.warnings),
                      "acceptance": np.asarray(bf.acceptance).tolist(), "wall_s": bf.wall_s}
    for w in bf.warnings:
        warnings.warn(f"blink posterior: {w}", DiagnosticsWarning, stacklevel=3)
    return bf.posterior


#: folded into the take model's key for the voice-quality take model (the acoustic one keeps its key)
VOICE_STREAM = 0x70C3


def voice_config(config: TakeConfig | None) -> TakeConfig:
    """The voice-quality take model's configuration: the acoustic one's (hidden size, priors, centring) on the
    ``"voice"`` layout, all residuals Gaussian (no predictive check has asked for Student-t there)."""
    return (config or TakeConfig())._replace(layout="voice", student=(), student_take=())


def _fit_take(fs, utterances, *, key, method, config, steps, num_draws, num_warmup, num_samples, progress, meta,
              layout: str = "acoustic"):
    """The take model of ``fs`` (None, recorded in ``meta["take"]`` with a warning, without paired takes);
    ``layout="voice"``: the voice-quality one (recorded in ``meta["take_voice"]``)."""
    field_, label = ("take", "take model") if layout == "acoustic" else ("take_voice", "voice-quality take model")
    lay = VOICE if layout == "voice" else ACOUSTIC
    try:
        td = build_take_data(fs, utterances=utterances, layout=lay)
        # padded to the whole corpus: the folds of a corpus and its full fit share compiled programs
        shape = td if utterances is None else build_take_data(fs, layout=lay)
    except InputError as e:
        meta[field_] = {"fitted": False, "reason": e.problem}
        warnings.warn(f"{label} not fitted: {e.problem}", DiagnosticsWarning, stacklevel=3)
        return None
    post, diag = fit_take(td, key=key, method=method, config=config or TakeConfig(), steps=steps,
                          num_draws=num_draws, num_warmup=num_warmup, num_samples=num_samples,
                          progress=progress, neutral_style=fs.neutral_style, pad_to=take_shape(shape))
    meta[field_] = {"fitted": True, "n_takes": int(td.length.size), "dropped_no_neutral": list(td.dropped),
                    "final_loss": float(np.nanmean(diag["losses"][-100:])) if "losses" in diag else None}
    if method == "nuts" and (diag.get("divergences", 0) or diag.get("rhat_max", 1.0) > 1.01):
        warnings.warn(f"{label} NUTS: {diag.get('divergences')} divergences, worst contour r-hat "
                      f"{diag.get('rhat_max', float('nan')):.3f}", DiagnosticsWarning, stacklevel=3)
    return post


def blink_takes(fs, utterances=None) -> list:
    """:class:`~bayes_sfc.models.blinks.BlinkTake` of every take with motion (of ``utterances``)."""
    use = None if utterances is None else set(int(u) for u in utterances)
    ev = fs.blinks
    out = []
    for k, dur in ev.takes():
        if use is not None and k not in use:
            continue
        u = fs.utterances[k]
        out.append(BlinkTake(actor=u["actor"], style=u["style"], duration=dur, onsets=ev.onsets_of(k), id=u["id"]))
    return out
