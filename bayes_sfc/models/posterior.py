"""Fitted Bayesian generators: posterior draws and prediction of stylised contours.

:class:`GeneratorPosterior` holds numpy arrays only (posterior draws of the
flat weights ``z``, the pooling scales ``tau`` and the noise ``sigma``) and the
metadata needed to predict: actors, styles, feature groups, the scaler, the
(actor, style) group keys.  :func:`predict_contours` draws contours for any
syllable count, actor (or a new one) and style with an explicit PRNG key and
returns an :class:`xarray.Dataset` with named dimensions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import xarray as xr

from ..errors import UnknownStyleError
from ..features.acoustic import POINTS
from ..features.ramps import ramps_at
from ..jaxconfig import configure
from .data import GroupSpec, Scaler
from .generator_types import Dims, GeneratorConfig
from .generators import contour_mean, hidden_features, unpack

__all__ = ["GeneratorPosterior", "predict_contours", "predict_mean_std", "POINT_COORDS"]

#: The point coordinates within a syllable (:data:`bayes_sfc.features.acoustic.POINTS`; the old name kept).
POINT_COORDS = POINTS


@dataclass
class GeneratorPosterior:
    """Posterior of the contour generators (see :mod:`bayes_sfc.models.generators`)."""

    config: GeneratorConfig
    dims: Dims
    draws: dict                 # z (S, P), tau (S, 2, G, 1, D) [hierarchical], sigma (S, n_styles, G, D)
    actors: tuple
    styles: tuple
    groups: tuple               # GroupSpec
    group_keys: tuple           # ((actor, style), ...) of the K groups
    scaler: Scaler
    inference: dict = field(default_factory=dict)

    @property
    def num_draws(self) -> int:
        return int(self.draws["z"].shape[0])

    @property
    def style_idx(self) -> np.ndarray:
        return np.array([self.styles.index(s) for _, s in self.group_keys], dtype=np.int32)

    def group_index(self, actor: str, style: str) -> int | None:
        try:
            return self.group_keys.index((actor, style))
        except ValueError:
            return None

    def check_style(self, style: str) -> int:
        if style not in self.styles:
            raise UnknownStyleError(None, f"unknown style {style!r}; known styles: {', '.join(self.styles)}")
        return self.styles.index(style)


def _padded(n: int) -> int:
    """Syllable counts are padded to a multiple of 8 so prediction compiles once per size class."""
    return max(8, int(np.ceil(n / 8.0)) * 8)


@lru_cache(maxsize=32)
def _predict_fn(config: GeneratorConfig, dims: Dims, n_pad: int, known: bool):
    """A jitted (draw-vectorised) function: weights of one group → contour means (n_pad, G, D)."""
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    def one(z, tau, style_idx, k, s, eps):
        w = unpack(z, tau, dims, style_idx, config)
        if config.prior == "independent":
            W1, b1, V = w["W1"][k], w["b1"][k], w["V"][k]
        else:
            W1, b1 = w["W1"], w["b1"]
            V = w["V"][k] if known else w["Vs"][s] + w["tau_actor"] * eps
        return W1, b1, V

    def f(z, tau, style_idx, X, k, s, eps):
        def per_draw(zi, taui, epsi):
            W1, b1, V = one(zi, taui, style_idx, k, s, epsi)
            h = hidden_features(X[None], W1 if W1.ndim == 3 else W1, b1)
            return contour_mean(h, V[None])[0]
        return jax.vmap(per_draw)(z, tau, eps)

    return jax.jit(f)


def predict_mean_std(post: GeneratorPosterior, n_syllables: int, actor: str | None, style: str, *, key,
                     num_draws: int | None = None, noise: bool = False, draw_indices=None,
                     positions=None) -> tuple[np.ndarray, np.ndarray]:
    """Raw (un-standardised) contour draws (S, n, G, D) and the per-draw noise sd (S, G, D).

    ``actor=None`` or an actor without data in ``style`` draws a new actor from
    the style level (hierarchical prior only).  ``draw_indices`` picks the
    posterior draws explicitly (else all, or ``num_draws`` resampled with ``key``).
    ``positions`` (default ``0 … n-1``) may include the virtual syllables -1 and n.
    """
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    s = post.check_style(style)
    k = post.group_index(actor, style) if actor is not None else None
    known = k is not None
    if not known and post.config.prior != "hierarchical":
        raise UnknownStyleError(None, f"no generator for actor {actor!r} in style {style!r} and the "
                                      f"independent prior cannot predict a new actor; known: "
                                      f"{', '.join(f'{a}/{st}' for a, st in post.group_keys)}")
    S = post.num_draws
    k_pick, k_eps, k_noise = jax.random.split(key, 3)
    if draw_indices is not None:
        idx = np.asarray(draw_indices, dtype=int)
    elif num_draws is None:
        idx = np.arange(S)
    else:
        idx = np.asarray(jax.random.choice(k_pick, S, (num_draws,), replace=num_draws > S))
    z = jnp.asarray(post.draws["z"][idx])
    tau = jnp.asarray(post.draws["tau"][idx]) if "tau" in post.draws else jnp.zeros((len(idx), 2, post.dims.G, 1, post.dims.D))
    pos = np.arange(n_syllables) if positions is None else np.asarray(positions)
    n_rows = len(pos)
    n_pad = _padded(n_rows)
    X = jnp.asarray(np.pad(ramps_at(n_syllables, pos), ((0, n_pad - n_rows), (0, 0))), jnp.float32)
    H = post.config.hidden
    eps = jax.random.normal(k_eps, (len(idx), post.dims.G, H + 1, post.dims.D))
    fn = _predict_fn(post.config, post.dims, n_pad, known)
    mu = np.asarray(fn(z, tau, jnp.asarray(post.style_idx), X, -1 if k is None else k, s, eps))[:, :n_rows]
    sig = post.draws["sigma"][idx][:, s]                               # (S', G, D) standardised
    if noise:
        mu = mu + sig[:, None] * np.asarray(jax.random.normal(k_noise, mu.shape))
    raw = mu * post.scaler.sd + post.scaler.mean
    return raw, sig * post.scaler.sd


def predict_contours(post: GeneratorPosterior, n_syllables: int, *, actor: str | None, style: str, key,
                     num_draws: int | None = None, noise: bool = False):
    """Draws of stylised contours as an :class:`xarray.Dataset`.

    Parameters
    ----------
    post : GeneratorPosterior
    n_syllables : int
        Any length, including lengths never seen in training.
    actor : str or None
        A training actor, or None for a new actor (drawn from the style level).
    style : str
    key : jax PRNG key
    num_draws : int, optional
        Resample this many posterior draws (default: all stored draws).
    noise : bool
        Add the observation noise (posterior predictive of observed values)
        instead of returning the noise-free contour.

    Returns
    -------
    xarray.Dataset
        One variable per feature group: ``melody`` (draw, syllable, point) in
        semitones re register, ``rhythm`` and ``energy`` (draw, syllable); visual
        groups get a ``<group>_feature`` dimension (channel-major, 3 points each).

    Examples
    --------
    >>> ds = predict_contours(post, 25, actor=None, style="anger", key=jax.random.key(0))  # doctest: +SKIP
    >>> ds["melody"].mean("draw")                                                        # doctest: +SKIP
    """
    raw, _ = predict_mean_std(post, n_syllables, actor, style, key=key, num_draws=num_draws, noise=noise)
    data = {}
    for g, spec in enumerate(post.groups):
        vals = raw[:, :, g, :spec.dim]
        if spec.name == "melody":
            data[spec.name] = (("draw", "syllable", "point"), vals)
        elif spec.dim == 1:
            data[spec.name] = (("draw", "syllable"), vals[..., 0])
        else:
            data[spec.name] = (("draw", "syllable", f"{spec.name}_feature"), vals)
    coords = {"draw": np.arange(raw.shape[0]), "syllable": np.arange(n_syllables)}
    if any(s.name == "melody" for s in post.groups):
        coords["point"] = list(POINT_COORDS)
    return xr.Dataset(data, coords=coords, attrs={"actor": actor or "(new actor)", "style": style,
                                                   "n_syllables": n_syllables})
