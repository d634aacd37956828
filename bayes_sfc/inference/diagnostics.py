"""Diagnostics in an arviz 1.x / xarray DataTree, judged on predicted contours.

Weight-space r-hat is meaningless for neural networks (hidden units can be
permuted and sign-flipped without changing the function), so convergence is
judged on what the model *predicts*: the contour means of every (actor, style)
group at a grid of sentence lengths.  For NUTS we report divergences, the
worst predictive r-hat and the smallest bulk ESS over that grid; for SVI the
ELBO trace and whether it has flattened.  :func:`warnings_for` turns bad values
into clear messages.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..features.ramps import ramps
from ..jaxconfig import configure
from ..models.generators import contour_mean, hidden_features, unpack

__all__ = ["GRID_LENGTHS", "group_contours", "svi_diagnostics", "nuts_diagnostics", "warnings_for",
           "RHAT_LIMIT", "psis_check", "PARETO_K_LIMIT"]

#: Pareto k̂ above which importance weights of a variational posterior are unreliable (Yao et al. 2018,
#: "Yes, but did it work?: evaluating variational inference"): the guide then misses mass the posterior has.
PARETO_K_LIMIT = 0.7

GRID_LENGTHS = (3, 8, 14)
RHAT_LIMIT = 1.05


def group_contours(draws: dict, config, dims, style_idx, *, lengths=GRID_LENGTHS, batch: int = 100) -> dict:
    """Standardised contour means of every group at each grid length: {n: (S, K, n, G, D)}."""
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    style_idx = jnp.asarray(style_idx)

    def one(z, tau, X):
        w = unpack(z, tau, dims, style_idx, config)
        return contour_mean(hidden_features(X, w["W1"], w["b1"]), w["V"])

    f = jax.jit(jax.vmap(one, in_axes=(0, 0, None)))
    z = draws["z"]
    S = z.shape[0]
    tau = draws.get("tau")
    if tau is None:
        tau = np.zeros((S, 2, dims.G, 1, dims.D), np.float32)
    out = {}
    for n in lengths:
        X = jnp.asarray(np.broadcast_to(ramps(n), (dims.K, n, dims.R)), jnp.float32)
        parts = [np.asarray(f(jnp.asarray(z[i:i + batch]), jnp.asarray(tau[i:i + batch]), X))
                 for i in range(0, S, batch)]
        out[n] = np.concatenate(parts)
    return out


def _contour_dataset(contours: dict, chains: int, out_mask):
    data = {}
    for n, arr in contours.items():
        S = arr.shape[0]
        a = arr.reshape((chains, S // chains) + arr.shape[1:])
        a = np.where(np.asarray(out_mask)[None, None, None, None], a, np.nan)
        data[f"contour_n{n}"] = (("chain", "draw", "group", f"syllable_n{n}", "feature_group", "output"), a)
    return xr.Dataset(data)


def svi_diagnostics(losses: np.ndarray, contours: dict, out_mask):
    """DataTree with the ELBO trace and the predictive contour draws; summary dict."""
    losses = np.asarray(losses, float)
    n = len(losses)
    tail = losses[int(0.8 * n):]
    head = losses[int(0.6 * n):int(0.8 * n)]
    rel = float((np.mean(head) - np.mean(tail)) / max(abs(np.mean(tail)), 1.0)) if len(head) and len(tail) else 0.0
    summary = {"method": "svi", "final_loss": float(np.mean(tail[-max(1, len(tail) // 4):])),
               "relative_change_last_40pct": rel, "finite": bool(np.all(np.isfinite(losses)))}
    tree = xr.DataTree.from_dict({
        "/posterior_predictive": _contour_dataset(contours, 1, out_mask),
        "/elbo": xr.Dataset({"loss": (("step",), losses)}),
    })
    return tree, summary


def nuts_diagnostics(result, contours: dict, out_mask):
    """DataTree with sample stats and predictive contours; summary with r-hat / ESS of contours."""
    # lazy: JAX, numpyro and arviz (which imports both) load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import arviz as az

    chains = result.chains
    ds = _contour_dataset(contours, chains, out_mask)
    rhats, esss = [], []
    for name, da in ds.data_vars.items():
        a = np.asarray(da.values)
        flat = a.reshape(a.shape[:2] + (-1,))
        keep = np.all(np.isfinite(flat), axis=(0, 1))
        flat = flat[..., keep]
        rhats.append(np.asarray(az.rhat(flat)))
        esss.append(np.asarray(az.ess(flat)))
    r = np.concatenate([x.ravel() for x in rhats])
    e = np.concatenate([x.ravel() for x in esss])
    div = np.asarray(result.sample_stats.get("diverging", np.zeros((chains, 1))))
    steps = np.asarray(result.sample_stats.get("num_steps", np.zeros((chains, 1))))
    max_steps = 2 ** result.settings.get("max_tree_depth", 10) - 1
    summary = {"method": "nuts", "divergences": int(div.sum()), "draws": int(div.size),
               "predictive_rhat_max": float(np.nanmax(r)), "predictive_rhat_median": float(np.nanmedian(r)),
               "predictive_ess_bulk_min": float(np.nanmin(e)),
               "fraction_at_max_tree_depth": float(np.mean(steps >= max_steps)),
               "mean_accept_prob": float(np.mean(result.sample_stats.get("accept_prob", np.nan)))}
    stats = xr.Dataset({k: (("chain", "draw"), np.asarray(v)) for k, v in result.sample_stats.items()})
    tree = xr.DataTree.from_dict({"/posterior_predictive": ds, "/sample_stats": stats})
    return tree, summary


def warnings_for(summary: dict) -> list[str]:
    """Plain-language warnings for bad diagnostics (empty when all is well)."""
    out = []
    if summary.get("method") == "svi":
        if not summary.get("finite", True):
            out.append("SVI loss became non-finite: the fit is not usable; try a smaller learning rate")
        elif summary.get("relative_change_last_40pct", 0) > 0.01:
            out.append(f"SVI has not converged: the ELBO loss still fell by "
                       f"{100 * summary['relative_change_last_40pct']:.1f}% over the last 40% of steps; "
                       "run more steps (--steps)")
    if summary.get("method") == "nuts":
        if summary.get("divergences", 0) > 0:
            out.append(f"NUTS had {summary['divergences']} divergent transitions out of {summary['draws']}: "
                       "the posterior may be biased")
        if summary.get("predictive_rhat_max", 1.0) > RHAT_LIMIT:
            out.append(f"NUTS chains disagree on predicted contours: worst predictive r-hat "
                       f"{summary['predictive_rhat_max']:.3f} > {RHAT_LIMIT}; run longer or more chains")
        if summary.get("predictive_ess_bulk_min", 1e9) < 100:
            out.append(f"few effective draws of predicted contours (min bulk ESS "
                       f"{summary['predictive_ess_bulk_min']:.0f} < 100)")
        if summary.get("fraction_at_max_tree_depth", 0) > 0.5:
            out.append(f"{100 * summary['fraction_at_max_tree_depth']:.0f}% of NUTS steps hit the maximum tree "
                       "depth: sampling is inefficient")
    return out


def psis_check(log_ratios: np.ndarray) -> dict:
    """Pareto-smoothed importance sampling's check of a variational posterior (arviz-stats' ``psislw``).

    ``log_ratios`` (S,): ``log p(data, z) − log q(z)`` at S guide draws (``fit_svi(log_ratio_draws=S)``).
    Returns the Pareto shape ``k_hat`` of the ratios' upper tail (below :data:`PARETO_K_LIMIT`: the guide
    covers the posterior well enough for importance weights; above it, the guide is too narrow somewhere),
    the effective sample size of the smoothed weights (``1 / Σ w²``), and S.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> psis_check(rng.normal(0.0, 0.1, 1000))["k_hat"] < 0.5           # a guide close to the posterior
    True
    >>> psis_check(rng.normal(0.0, 5.0, 1000))["k_hat"] > 0.7        # ratios spread over many nats: it is not
    True
    """
    # lazy: arviz-stats' array functions load with arviz only where a check is made
    from arviz_stats.base.array import array_stats

    r = np.asarray(log_ratios, np.float64)
    if r.ndim != 1 or r.size < 10 or not np.all(np.isfinite(r)):
        raise ValueError(f"psis_check needs at least 10 finite log ratios in one dimension, got shape {r.shape}")
    # arviz-stats smooths the ratios of LOO, 1 / likelihood: it takes the *negative* log ratios (log likelihoods)
    lw, k = array_stats.psislw(-r, axis=-1)
    lw = np.asarray(lw, np.float64)
    w = np.exp(lw - np.max(lw))
    w = w / w.sum()
    return {"k_hat": float(np.asarray(k)), "ess": float(1.0 / np.sum(w ** 2)), "n": int(r.size)}
