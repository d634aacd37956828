"""Bayesian contour generators: one-hidden-layer MLPs with a hierarchical prior.

Parametrisation (why it works with hidden-unit symmetry)
--------------------------------------------------------
A naive hierarchy over *all* weights of separate networks pools nothing useful:
hidden unit 3 of one network need not play the role of unit 3 of another, and
permuting or sign-flipping units leaves each network's function unchanged, so
the group mean of the weights is meaningless.  We therefore share the **hidden
layer** of each feature group across all (actor, style) groups — the same
``H`` (17) logistic features of the position ramps — and pool only the
**output layer**, whose weights refer to those shared features and so mean the
same thing in every group::

    h        = logistic(x · W1[g] + b1[g])                      shared hidden features
    V0[g]                                                         global output layer
    Vs[s, g] = V0[g] + τ_style[g] · η[s, g]                       style level
    V[k, g]  = Vs[s_k, g] + τ_actor[g] · ε[k, g]                  (actor, style) level
    y[k, n, g, d] ~ N(h · V[k, g, :, d], σ[s_k, g, d])            masked likelihood

with ``W1, b1 ~ N(0, w1_scale)``, ``V0 ~ N(0, 1/H)``, ``η, ε ~ N(0, 1)``,
``τ_style ~ HalfNormal(0.5)``, ``τ_actor ~ HalfNormal(0.3)`` per output and
``σ ~ HalfNormal(1)`` per (style, output).  ``V`` includes the output bias as
its last row.  Offsets are non-centred.  A style or actor with few sentences is
pulled towards the style level and the global level; a **new actor** is
predicted by drawing a fresh ε around the style level.  Within one network the
shared hidden layer keeps its own symmetry, so weight r-hat stays meaningless:
convergence is judged on predicted contours (:mod:`bayes_sfc.inference.diagnostics`).

``prior="independent"`` is the comparison model: each (actor, style) group has
its own hidden and output layers with the same fixed priors and no pooling.

Implementation
--------------
All Gaussian weights are one standard-normal sample site ``z`` (unpacked and
scaled by :func:`unpack`), the τ's one site ``tau``, the noise scales one site
``sigma``.  Few sites keep the JIT compile time small (each separate site adds
its own random-number and transform code to the compiled ELBO), and everything
is vectorised over the K groups and the G feature groups with ``einsum``: no
Python loop over groups, so compile time does not grow with the number of
groups.  Values are standardised (see :mod:`bayes_sfc.models.data`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# JAX and numpyro are imported inside the functions (a dictionary look-up once loaded): importing this
# module must not import JAX before bayes_sfc.jaxconfig.configure_jax() has run.
# the light part (configuration, dimensions, layout of z) lives apart so that loading a model imports no numpyro
from .generator_types import Dims, GeneratorConfig, z_layout, z_size  # noqa: F401  (re-exported)

__all__ = ["GeneratorConfig", "Dims", "z_layout", "unpack", "generator_model", "hidden_features", "contour_mean"]


def _blocks(z, dims: Dims, config: GeneratorConfig) -> dict:
    out, o = {}, 0
    for name, shape in z_layout(dims, config).items():
        n = int(np.prod(shape))
        out[name] = z[..., o:o + n].reshape(z.shape[:-1] + shape)
        o += n
    return out


def unpack(z, tau, dims: Dims, style_idx, config: GeneratorConfig) -> dict:
    """Weights of one draw: ``W1``, ``b1`` (shared or per group), ``V`` (K, G, H+1, D), and for the
    hierarchical prior the style-level ``Vs`` (S, G, H+1, D) and ``tau_actor`` (G, 1, D)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    b = _blocks(z, dims, config)
    H = config.hidden
    W1 = config.w1_scale * b["W1"]
    b1 = config.w1_scale * b["b1"]
    if config.prior == "independent":
        return {"W1": W1, "b1": b1, "V": b["V"] / jnp.sqrt(H)}
    tau_s = config.tau_style_scale * tau[0]
    tau_a = config.tau_actor_scale * tau[1]
    Vs = b["V0"][None] / jnp.sqrt(H) + tau_s[None] * b["eta"]
    V = Vs[style_idx] + tau_a[None] * b["eps"]
    return {"W1": W1, "b1": b1, "V": V, "Vs": Vs, "tau_actor": tau_a}


def hidden_features(X, W1, b1):
    """Logistic hidden layer: X (K, N, R), W1 (G, R, H) or (K, G, R, H) → (K, N, G, H+1) with a bias column."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    if W1.ndim == 3:
        a = jnp.einsum("knr,grh->kngh", X, W1) + b1[None, None]
    else:
        a = jnp.einsum("knr,kgrh->kngh", X, W1) + b1[:, None]
    h = jax.nn.sigmoid(a)
    return jnp.concatenate([h, jnp.ones(h.shape[:-1] + (1,), h.dtype)], axis=-1)


def contour_mean(h, V):
    """Output layer: h (K, N, G, H+1), V (K, G, H+1, D) → (K, N, G, D)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    return jnp.einsum("kngh,kghd->kngd", h, V)


def generator_model(X, style_idx, out_mask, *, n_styles: int, Y=None, M=None,
                    config: GeneratorConfig = GeneratorConfig()):
    """numpyro model of every (actor, style) group and feature group at once.

    Parameters
    ----------
    X : (K, N, R) ramps
    style_idx : (K,) int, style of each group
    out_mask : (G, D) bool, which outputs exist
    n_styles : int
    Y, M : (K, N, G, D) standardised values and observed-mask (None: prior predictive mean)
    config : GeneratorConfig
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import numpyro
    import numpyro.distributions as dist

    K, N, R = X.shape
    G, D = out_mask.shape
    dims = Dims(K, n_styles, G, D, R)
    z = numpyro.sample("z", dist.Normal(0.0, 1.0).expand([z_size(dims, config)]).to_event(1))
    tau = None
    if config.prior == "hierarchical":
        tau = numpyro.sample("tau", dist.HalfNormal(1.0).expand([2, G, 1, D]).to_event(4))
    sigma = numpyro.sample("sigma", dist.HalfNormal(config.sigma_scale).expand([n_styles, G, D]).to_event(3))
    w = unpack(z, tau, dims, style_idx, config)
    mu = contour_mean(hidden_features(X, w["W1"], w["b1"]), w["V"])
    if Y is None:
        return mu
    with numpyro.handlers.mask(mask=M & out_mask[None, None]):
        numpyro.sample("obs", dist.Normal(mu, sigma[style_idx][:, None]), obs=Y)
    return mu
