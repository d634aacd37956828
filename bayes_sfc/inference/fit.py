"""Fitting the Bayesian generators: data → :class:`GeneratorPosterior` with diagnostics."""

from __future__ import annotations

import warnings
from functools import partial

import numpy as np

from ..jaxconfig import configure
from ..models.data import GeneratorData
from ..models.generators import Dims, GeneratorConfig, generator_model
from ..models.posterior import GeneratorPosterior

__all__ = ["model_kwargs", "fit_generators", "DiagnosticsWarning"]


class DiagnosticsWarning(UserWarning):
    """Raised (as a warning) when inference diagnostics look bad."""


def model_kwargs(data: GeneratorData) -> dict:
    configure()
    import jax.numpy as jnp

    return dict(X=jnp.asarray(data.X, jnp.float32), style_idx=jnp.asarray(data.style_idx),
                out_mask=jnp.asarray(data.out_mask), Y=jnp.asarray(data.Y, jnp.float32),
                M=jnp.asarray(data.M))


def fit_generators(data: GeneratorData, *, key, method: str = "svi", config: GeneratorConfig = GeneratorConfig(),
                   steps: int = 4000, lr: float = 0.01, num_draws: int = 400, num_warmup: int = 300,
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
