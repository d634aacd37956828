"""Fitting the take model: SVI (default) or NUTS on the collapsed posterior, then exact θ draws.

The output layer and the take effects are integrated out in
:func:`bayes_sfc.models.take.take_model`, so both samplers see only the hidden
layer, the global level and the scales (a few hundred parameters).  After
either, every posterior draw gets one draw of each style's output layer from its
exact Gaussian conditional.  Convergence is judged on *predicted contours*
(the conditional-mean contour of every training take, per draw): weight-space
r-hat is meaningless under hidden-unit symmetry.
"""

from __future__ import annotations

import time
from functools import lru_cache, partial

import numpy as np
from scipy.stats import gamma

from ..jaxconfig import configure
from ..models.take import (TakeConfig, _group_parts, derived, has_tails, layout_of, residual_sd_factor,
                           simulate_bucket, style_stats_all, tail_df, tail_sites, take_model)
from ..models.take_data import TakeData, buckets
from ..models.take_gram import MISSING_PAD, chain_links
from ..models.take_posterior import TakePosterior, model_sites, stored_sites
from ..models.take_repeats import repeat_contrasts, share_statistics
from ..seeds import numpy_rng
from .diagnostics import psis_check
from .nuts import fit_nuts, unconstrained_covariance, unconstrained_draws, variance_ratios
from .svi import fit_svi

__all__ = ["take_model_data", "take_shape", "shared_shape", "chain_indices", "fit_take", "contour_draws", "contour_rows", "predictive_draws", "take_share_draws"]

#: folded into the fit's key for the take-share draws (:func:`take_share_draws`), apart from the fit's own split
TAKE_SHARE_STREAM = 0x5E7A

import os

#: length classes of the takes (fewer: faster compile, more padding)
N_BUCKETS = int(os.environ.get("BAYES_SFC_TAKE_BUCKETS", "1"))


def take_shape(td: TakeData) -> dict:
    """The sizes :func:`take_model_data` pads to (``pad_to``) for the folds of ``td``'s corpus to share them.

    ``{"takes", "syllables", "sentences", "observed_<group>", "observed_take_<group>", "missing_<group>"}``:
    ``td``'s takes, longest take, sentences, observed syllables and takes with an observed value per feature
    group and the most values one take's likelihood marginalises
    (:func:`~bayes_sfc.models.take_gram.chain_links`).  A fold's training takes are a subset of the corpus's, so each of
    its counts is at most the corpus's: padded to them, every fold of a corpus (and the fit of the whole
    corpus) has the same shapes, hence the same compiled programs.  The data are arguments of the compiled
    SVI loop, so JAX's persistent cache serves every fold after the first.  Padding is exact (a padded take
    has no observed value, a padded sentence or Student-t weight only its prior) and :func:`fit_take`
    removes it from what it returns.
    """
    out = {"takes": int(td.length.size), "syllables": int(td.Y.shape[1]), "sentences": len(td.sentences)}
    for name, d0, Dg in td.layout.groups:
        real = np.arange(td.Y.shape[1])[None] < td.length[:, None]
        out[f"observed_{name}"] = int((td.M[..., d0:d0 + Dg].any(-1) & real).sum())
        out[f"observed_take_{name}"] = int((td.M[..., d0:d0 + Dg].any(-1) & real).any(-1).sum())
        out[f"missing_{name}"] = int(chain_links(td.M[..., d0:d0 + Dg], real)[2].shape[1])
    return out


def shared_shape(tds) -> dict:
    """The smallest sizes every one of ``tds`` (the training sets of a corpus's folds) pads to: the largest of
    their :func:`take_shape` entries.  Tighter than the corpus's own shape: on EmoDB's four leave-sentences-out
    folds 41 takes instead of 53 (the collapsed likelihood's gradient 17 ms at 41 takes, 21 ms at 53)."""
    out: dict = {}
    for td in tds:
        for k, v in take_shape(td).items():
            out[k] = max(out.get(k, 0), v)
    return out


def take_model_data(td: TakeData, *, n_buckets: int = N_BUCKETS, pad_to: dict | None = None) -> dict:
    """The jnp data dict :func:`~bayes_sfc.models.take.take_model` reads (the groups of ``td.layout``).

    ``pad_to`` (:func:`take_shape` of the corpus ``td`` is drawn from): pad each bucket's takes and
    syllables, the sentences and the Student-t weight vectors to at least those sizes (padded takes have
    no row; :func:`unpad_contours`, :func:`unpad_sites`, :func:`unpad_thetas` remove the padding again).
    The real sizes are under ``"unpadded"``.
    """
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    def jb(b):
        return {k: (jnp.asarray(v, jnp.float32) if v.dtype.kind == "f" else jnp.asarray(v))
                for k, v in b.items() if k != "take"}

    pad_to = pad_to or {}
    bks = buckets(td, n_buckets=n_buckets)
    real = {"shapes": tuple(tuple(int(n) for n in b["Y"].shape[:2]) for b in bks), "n_sentences": len(td.sentences)}
    bks = [_pad_bucket(b, pad_to.get("takes", 0), pad_to.get("syllables", 0)) for b in bks]
    counts = tail_indices(bks, td.layout.groups, at_least=pad_to)
    real.update({k: v for k, v in counts.items() if k.startswith("observed_")})
    counts = {k: v for k, v in counts.items() if k.startswith("n_tail")}
    chain_indices(bks, td.layout.groups, at_least=pad_to)
    return {"buckets": [jb(b) for b in bks], "n_styles": len(td.styles), "n_actors": len(td.actors),
            "n_sentences": max(len(td.sentences), int(pad_to.get("sentences", 0))), **counts, "unpadded": real}


def _pad_bucket(b: dict, takes: int, syllables: int) -> dict:
    """A bucket of :func:`~bayes_sfc.models.take_data.buckets` with at least ``takes`` takes and ``syllables``
    syllables: the added entries zeros, no observed value, no row (take index −1)."""
    U, N = b["Y"].shape[:2]
    eu, en = max(int(takes) - U, 0), max(int(syllables) - N, 0)
    if eu == 0 and en == 0:
        return b
    out = {}
    for k, v in b.items():
        width = [(0, eu)] + ([(0, en)] if v.ndim > 1 else []) + [(0, 0)] * (v.ndim - 2)
        out[k] = np.pad(v, width, constant_values=-1 if k == "take" else 0)
    return out


def tail_indices(bks: list, groups, *, at_least: dict | None = None) -> dict:
    """Number the observed syllables of every feature group across the buckets (in place).

    Adds ``tail_index_<group>`` (U, N) int32 to each bucket: the syllable's entry in the group's vector of
    Student-t weights (:func:`~bayes_sfc.models.take.tail_sites`), or the vector's length (a dummy entry
    of weight 1) where none of the group's outputs is observed; and ``tail_index_take_<group>`` (U,), the
    same for the takes with an observed value of the group (their per-take weights).  Returns
    ``{"n_tail_<key>": length}``, the count of observed syllables (takes) or ``at_least["observed_<key>"]`` if
    larger (the extra weights: no syllable), and ``{"observed_<key>": count}``, for ``<key>`` each
    ``<group>`` and ``take_<group>``.
    """
    counts = {}
    for name, d0, Dg in groups:
        syl = [np.asarray(b["M"][..., d0:d0 + Dg]).any(-1) & np.asarray(b["row"]) for b in bks]
        for key, obs in ((name, syl), (f"take_{name}", [o.any(-1) for o in syl])):
            n = int(sum(o.sum() for o in obs))
            length = max(n, int((at_least or {}).get(f"observed_{key}", 0)))
            start = 0
            for b, o in zip(bks, obs):
                idx = np.full(o.shape, length, np.int32)
                idx[o] = start + np.arange(int(o.sum()), dtype=np.int32)
                start += int(o.sum())
                b[f"tail_index_{key}"] = idx
            counts[f"n_tail_{key}"] = length
            counts[f"observed_{key}"] = n
    return counts


def chain_indices(bks: list, groups, *, at_least: dict | None = None) -> dict:
    """The residual chain's links of every feature group, per bucket (in place).

    Adds ``prev_<group>``, ``next_<group>`` (U, N) and ``miss_<group>`` (U, M) int32 of
    :func:`~bayes_sfc.models.take_gram.chain_links` to each bucket, ``M`` widened to
    ``at_least["missing_<group>"]`` if larger (so that folds share shapes).  Returns
    ``{"missing_<group>": M}`` (the largest over the buckets).
    """
    out = {}
    for name, d0, Dg in groups:
        links = [chain_links(np.asarray(b["M"][..., d0:d0 + Dg]), np.asarray(b["row"])) for b in bks]
        width = max([lk[2].shape[1] for lk in links] + [int((at_least or {}).get(f"missing_{name}", 0))])
        for b, (prev, nxt, miss) in zip(bks, links):
            b[f"prev_{name}"], b[f"next_{name}"] = prev, nxt
            b[f"miss_{name}"] = np.pad(miss, ((0, 0), (0, width - miss.shape[1])), constant_values=MISSING_PAD)
        out[f"missing_{name}"] = width
    return out


def unpad_contours(contours: np.ndarray, data: dict, config: TakeConfig) -> np.ndarray:
    """Contours (…, values) of :func:`contour_values` on padded data, in the order of the unpadded data."""
    shapes = data["unpadded"]["shapes"]
    out, a = [], 0
    for name, d0, Dg in layout_of(config).groups:
        for bk, (U, N) in zip(data["buckets"], shapes):
            Up, Np = bk["Y"].shape[:2]
            block = contours[..., a:a + Up * Np * Dg].reshape(contours.shape[:-1] + (Up, Np, Dg))
            out.append(block[..., :U, :N, :].reshape(contours.shape[:-1] + (-1,)))
            a += Up * Np * Dg
    return np.concatenate(out, axis=-1)


def unpad_sites(draws: dict, data: dict, config: TakeConfig) -> dict:
    """Draws on padded data without the padding: the Student-t weights of the observed syllables only."""
    real = data["unpadded"]
    return {k: (np.asarray(v)[:, :real[f"observed_{k[len('tail_'):]}"]] if k in tail_sites(config) else v)
            for k, v in draws.items()}


def unpad_thetas(thetas: list, data: dict, config: TakeConfig) -> list:
    """θ draws (S, styles, Dg·q) on padded data without the padded sentences' columns (the last of each output's)."""
    extra = data["n_sentences"] - data["unpadded"]["n_sentences"]
    if extra == 0:
        return thetas
    out = []
    for (name, d0, Dg), th in zip(layout_of(config).groups, thetas):
        th = np.asarray(th)
        out.append(th.reshape(th.shape[:-1] + (Dg, -1))[..., :-extra].reshape(th.shape[:-1] + (-1,)))
    return out


def contour_rows(data: dict, config: TakeConfig = TakeConfig()) -> np.ndarray:
    """Which entries of :func:`contour_values` are real syllables (bool, same order); the others are the
    padding of shorter takes, whose contour is 0 whatever the parameters."""
    out = []
    for name, d0, Dg in layout_of(config).groups:
        for bk in data["buckets"]:
            row = np.asarray(bk["row"], bool)
            out.append(np.broadcast_to(row[..., None], row.shape + (Dg,)).reshape(-1))
    return np.concatenate(out)


def contour_cells(data: dict, config: TakeConfig = TakeConfig()) -> np.ndarray:
    """(style, output) cell of every entry of :func:`contour_values` as ``style · D + output`` (−1: padding).

    The mean of the contours over a cell's entries is the style's mean predicted value of that output over
    the data's syllables: what the data identify of a style's effect, whatever share of it the output
    layer's bias and its hidden units' weights each carry.
    """
    D = layout_of(config).n_out
    out = []
    for name, d0, Dg in layout_of(config).groups:
        for bk in data["buckets"]:
            row = np.asarray(bk["row"], bool)
            style = np.asarray(bk["style"], int)[:, None, None]
            cell = style * D + d0 + np.arange(Dg)[None, None, :]
            out.append(np.where(row[..., None], cell, -1).reshape(-1))
    return np.concatenate(out)


def contour_values(p: dict, thetas: list, data: dict, config: TakeConfig):
    """The contour means ``X θ`` of every training take and output, flattened (jnp; fixed order)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    out = []
    for g in range(len(layout_of(config).groups)):
        for bk in data["buckets"]:
            full = dict(bk, M=jnp.broadcast_to(bk["row"][..., None], bk["M"].shape))
            Xd = _group_parts(g, p, full, config, data["n_actors"], data["n_sentences"])[0]
            out.append(jnp.einsum("unp,up->un", Xd, thetas[g][bk["style"]]).reshape(-1))
    return jnp.concatenate(out)


@lru_cache(maxsize=8)
def _theta_fn(config: TakeConfig, n_styles: int, n_actors: int, n_sentences: int, of: str = "mean"):
    """Jitted, draw-vectorised θ draw and contours; the data is an argument, so one compiled program
    serves every data set of the same shape (refits, SBC).  ``of="mean"``: the contours of θ's
    conditional mean (what convergence is judged on); ``"draw"``: of the θ draw itself (a posterior draw
    of the contour, what SBC ranks a true contour among)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    def one(d, k, buckets_):
        data = {"buckets": buckets_, "n_styles": n_styles, "n_actors": n_actors, "n_sentences": n_sentences}
        p = derived(d, config)
        thetas, mus = [], []
        for g, (_, Q, u, Lq, mean) in enumerate(style_stats_all(p, data, config)):
            mu = mean[None] + jax.scipy.linalg.cho_solve((Lq, True), u[..., None])[..., 0]
            e = jax.random.normal(jax.random.fold_in(k, g), mu.shape)
            thetas.append(mu + jax.scipy.linalg.solve_triangular(jnp.swapaxes(Lq, -1, -2), e[..., None],
                                                                 lower=False)[..., 0])
            mus.append(mu)
        # conditional-mean contour of each training take (the quantity convergence is judged on), or the draw's
        return thetas, contour_values(p, mus if of == "mean" else thetas, data, config)

    return jax.jit(jax.vmap(one, in_axes=(0, 0, None)))


def _theta_and_contours(draws: dict, data: dict, config: TakeConfig, key, chunk: int = 50, of: str = "mean"):
    """θ draws (one per posterior draw) and the contours of the training takes: of θ's conditional mean
    (``of="mean"``) or of the θ draw (``"draw"``)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    if of not in ("mean", "draw"):
        raise ValueError(f"of must be 'mean' or 'draw', got {of!r}")
    f = _theta_fn(config, data["n_styles"], data["n_actors"], data["n_sentences"], of)
    S = draws["c0"].shape[0]
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(S))
    th_parts, c_parts = [], []
    chunk = min(chunk, S)
    for a in range(0, S, chunk):
        idx = np.minimum(np.arange(a, a + chunk), S - 1)          # the last chunk padded: one compiled shape
        n = min(chunk, S - a)
        th, c = f({k: jnp.asarray(np.asarray(v)[idx]) for k, v in draws.items()}, keys[idx], data["buckets"])
        th_parts.append([np.asarray(t)[:n] for t in th])
        c_parts.append(np.asarray(c)[:n])
    thetas = [np.concatenate([p[g] for p in th_parts]) for g in range(len(layout_of(config).groups))]
    return thetas, np.concatenate(c_parts)


def contour_draws(post: TakePosterior, td: TakeData) -> np.ndarray:
    """Conditional-mean contours (S, values) of the takes of ``td`` (for diagnostics and tests)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    data = take_model_data(td)
    draws = {k: post.draws[k] for k in stored_sites(post.config)}
    # the contours of θ's conditional *mean* use no randomness: the key only feeds the θ draws, which are
    # dropped here, so any fixed key gives the same contours (tests/test_take_model.py checks it)
    return _theta_and_contours(draws, data, post.config, jax.random.PRNGKey(0))[1]


@lru_cache(maxsize=8)
def _predictive_fn(config: TakeConfig, n_actors: int, n_sentences: int):
    """Jitted, draw-vectorised posterior predictive of the training takes (the data is an argument)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    def one(d, thetas, k, buckets_):
        p = derived(d, config)
        return jnp.concatenate([simulate_bucket(p, bk, config, n_actors, n_sentences, thetas,
                                                jax.random.fold_in(k, b)).reshape(-1)
                                for b, bk in enumerate(buckets_)])

    return jax.jit(jax.vmap(one, in_axes=(0, 0, 0, None)))


def predictive_draws(post: TakePosterior, td: TakeData, *, key, chunk: int = 50):
    """Posterior predictive draws of the takes of ``td``: one new take per posterior draw.

    Each draw of ``post`` (its sites and its θ draw) gives a new take of every training
    take's (actor, style, sentence): the contour mean plus fresh take effects and a
    residual path from the take covariance (:func:`~bayes_sfc.models.take.simulate_bucket`).
    The intervals of these draws are the model's *predictive* intervals, wider than
    those of :func:`contour_draws` (the contour means).

    Returns
    -------
    values : ndarray (S, n)
        The draws, model scale, flattened over (bucket, take, syllable, output).
    observed : ndarray (n,)
        The real values in the same order (model scale).
    mask : ndarray (n,) bool
        Which entries are observed real values (the rest: padding or unvoiced).

    Examples
    --------
    >>> values, y, m = predictive_draws(post, td, key=jax.random.PRNGKey(0))  # doctest: +SKIP
    >>> lo, hi = np.quantile(values[:, m], [0.05, 0.95], axis=0)             # doctest: +SKIP
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    data = take_model_data(td)
    f = _predictive_fn(post.config, data["n_actors"], data["n_sentences"])
    S = post.num_draws
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(S))
    parts = []
    chunk = min(chunk, S)
    for a in range(0, S, chunk):
        idx = np.minimum(np.arange(a, a + chunk), S - 1)          # the last chunk padded: one compiled shape
        d = {k: jnp.asarray(np.asarray(post.draws[k])[idx]) for k in stored_sites(post.config)}
        th = [jnp.asarray(np.asarray(post.draws[f"theta_{name}"])[idx]) for name, _, _ in post.layout.groups]
        parts.append(np.asarray(f(d, th, keys[idx], data["buckets"]))[:min(chunk, S - a)])
    obs = np.concatenate([np.asarray(bk["Y"]).reshape(-1) for bk in data["buckets"]])
    mask = np.concatenate([(np.asarray(bk["M"]) & np.asarray(bk["row"])[..., None]).reshape(-1)
                           for bk in data["buckets"]])
    return np.concatenate(parts), obs, mask


def take_share_draws(draws: dict, td: TakeData, config: TakeConfig, *, key) -> np.ndarray | None:
    """One exact draw of each group's take share ``r`` per posterior draw (:mod:`bayes_sfc.models.take_repeats`).

    Given a draw's take covariance, the Helmert contrasts of the repeated takes in ``td`` are ``N(0, r B)``;
    with a uniform prior on ``(0, 1]`` the conditional of ``r`` is an inverse gamma (shape ``n/2 − 1``, scale
    ``Q/2``) truncated at 1, drawn by inverting its CDF (through ``1/r``, a gamma truncated below at 1).
    A cut: ``r`` does not feed back into the other parameters, whose likelihood treats the takes as
    independent (repeated lines are few: 5 of EmoDB's 48 lines, 10 of its 53 expressive takes).  A Student-t
    group's contrasts are taken as Gaussian with the fitted residual variance, per take with the contrasted
    takes' own weights (:func:`_tail_moments`).  None if
    ``td`` has no
    repeated line.  Returns float32 (S, G).
    """
    cb = repeat_contrasts(td)
    if cb is None:
        return None
    S = int(np.asarray(draws["c0"]).shape[0])
    A, J = len(td.actors), len(td.sentences)
    rng = numpy_rng(key)
    weight_map = take_weight_map(td, config)
    G = len(layout_of(config).groups)
    Q, n = np.zeros((S, G)), np.zeros((S, G))
    for i in range(S):
        p = derived({k: np.asarray(draws[k][i], float) for k in stored_sites(config)}, config, xp=np)
        Q[i], n[i] = share_statistics(p, _tail_moments(cb, draws, config, i, weight_map), config, A, J)
    # the inversions over every draw at once (scipy's per-call overhead was most of their cost); draw i, group g
    # takes the (i·G + g)-th uniform of the key, as the draw-by-draw loop did: the same bytes
    u = rng.uniform(size=(S, G))
    a, b = n / 2.0 - 1.0, Q / 2.0
    ok = (a > 0) & (b > 0)                            # else too few values: the prior
    a_, scale = np.where(ok, a, 1.0), 1.0 / np.where(ok, b, 1.0)
    tail = gamma.sf(1.0, a_, scale=scale)             # P(1/r ≥ 1) under the untruncated conditional
    inv = gamma.isf(u * tail, a_, scale=scale)
    with np.errstate(divide="ignore"):
        r = np.where(tail < 1e-300, 1.0, 1.0 / inv)
    return np.clip(np.where(ok, r, 1.0 - u), 1e-6, 1.0).astype(np.float32)


def _tail_moments(cb: dict, draws: dict, config: TakeConfig, i: int, weight_map: dict | None = None) -> dict:
    """The contrasts bucket with a Gaussian stand-in for draw ``i``'s Student-t residuals (``tail_sw``).

    Per syllable: each t group's residual sd is multiplied by ``√mean(1/λ)`` over the training syllables'
    weights of the draw, where the draw has them (at fit time): the residual variance the fit gives the
    training syllables.  Without them, by ``√(ν / (ν − 2))``, the t residual's prior variance
    (:func:`~bayes_sfc.models.take.residual_sd_factor`), which over-states it where the residuals are
    lighter-tailed than t(ν).  Per take: the contrasted takes' own weights, exactly (a contrast
    ``Σ_u a_u y_u`` has residual variance ``Σ_u a_u² / λ_u`` times the unit one), where the draw has them and
    ``weight_map`` (:func:`take_weight_map`) places ``td``'s takes in their vector; else the prior factor.
    """
    if not has_tails(config):
        return cb
    f = residual_sd_factor(config)
    groups = layout_of(config).groups
    C, N = cb["row"].shape
    sw = []
    for g, (name, d0, _) in enumerate(groups):
        fg = np.full(C, f[d0])
        for site, on, df in ((f"tail_{name}", config.student, config.student_df),
                             (f"tail_take_{name}", config.student_take, config.student_take_df)):
            if name not in on or site not in draws:
                continue
            lam = np.asarray(draws[site][i], float)
            if site.startswith("tail_take_"):
                if weight_map is None:
                    continue
                idx = weight_map[name]
                inv = np.where(idx >= 0, 1.0 / lam[np.maximum(idx, 0)], df / (df - 2.0))   # (takes of td,)
                fg = fg * np.sqrt((cb["coef"] ** 2 @ inv) * (df - 2.0) / df)
            else:
                fg = fg * np.sqrt(np.mean(1.0 / lam) * (df - 2.0) / df)
        sw.append(np.broadcast_to(fg[:, None], (C, N)))
    return dict(cb, tail_sw=np.stack(sw, axis=-1))


def take_weight_map(td: TakeData, config: TakeConfig) -> dict:
    """``{group: (takes of td,) int}``: each take's entry in the group's vector of take weights (``tail_take_<group>``
    of a fit of ``td``, padding removed), −1 for a take with no observed value of the group.

    The numbering of :func:`tail_indices` over the buckets of :func:`take_model_data`: padding appends takes
    with no observed value, so it does not move the real takes' entries.
    """
    bks = buckets(td, n_buckets=N_BUCKETS)
    counts = tail_indices(bks, layout_of(config).groups)
    out = {}
    for name in config.student_take:
        m = np.full(td.length.size, -1, np.int64)
        for b in bks:
            idx = np.asarray(b[f"tail_index_take_{name}"])
            real = idx < counts[f"n_tail_take_{name}"]
            m[np.asarray(b["take"])[real]] = idx[real]
        out[name] = m
    return out


#: the take model's SVI schedule: Adam's step size decays exponentially from ``lr`` to ``lr_end`` over the steps.
#: On the shared EmoDB set (``TakeConfig()`` of stop 10, lowrank guide; −ELBO by 200 particles at the end, seed 2):
#: 3000 steps at a constant 0.01 (the earlier default) 2219.6; 1000 steps 0.03 → 0.003 2205.5; 600 steps 2230.1.
#: Stop 26, with :data:`TAKE_GUIDE` (EmoDB, the generators report's first three leave-sentences-out training sets,
#: −ELBO averaged over the last 50 steps): 400 steps 0.05 → 0.005 1703 / 1711 / 1850 in 2.35 s a fold, against
#: 1727 / 1743 for the earlier default (lowrank guide, 1000 steps 0.03 → 0.003, 6.6 s) and 1692 / 1701 for the
#: hybrid guide at 1000 steps; 200 steps 1752 / 1759 / 1898.
TAKE_STEPS, TAKE_LR, TAKE_LR_END = 400, 0.05, 0.005

#: the take model's SVI guide (:func:`~bayes_sfc.inference.svi.make_guide`): mean-field over the hidden layer
#: (``W1``, ``b1``: 264 weights on EmoDB, tied to each other by hidden-unit symmetry more than by the data) and the
#: Student-t precision weights (one per syllable, each seen by its own syllable only; melody's per take, each seen
#: by its own take only); a low-rank multivariate
#: normal over the rest (the global level, the scale hierarchy, the AR(1) and LKJ sites: some 275 values), where
#: the posterior's correlations sit (a take-level sd and its spread, the log-sd levels of one cell).  On EmoDB
#: it reaches a lower −ELBO in 400 steps than the all-low-rank guide in 1000 (stop 26, :data:`TAKE_STEPS`): the
#: low-rank factor over all ~1270 values (733 of them Student-t weights) was slow to optimise.
TAKE_GUIDE = ("hybrid", ("W1", "b1", "tail_*"))


def fit_take(td: TakeData, *, key, method: str = "svi", config: TakeConfig = TakeConfig(), steps: int = TAKE_STEPS,
             lr: float = TAKE_LR, lr_end: float | None = TAKE_LR_END, num_draws: int = 400, num_warmup: int = 500, num_samples: int = 500,
             num_chains: int = 2, max_tree_depth: int = 8, guide: str | tuple = TAKE_GUIDE, progress: bool = False,
             neutral_style: str = "neutral", nuts_init: str = "svi", dense_mass: bool = True,
             nuts_hidden: str = "svi", nuts_mass: str = "svi_fixed",
             nuts_precision: str = "float64", nuts_chains: str = "vectorized", nuts_target_accept: float = 0.9,
             pad_to: dict | None = None, svi_log_ratios: int = 0) -> tuple[TakePosterior, dict]:
    # over 60 lines: a 33-line docstring (every NUTS option, padding); the body (~30 lines) dispatches to fit_svi / _nuts_draws and makes the posterior (_posterior_of)
    """Fit the take model to ``td`` by SVI or NUTS.

    For NUTS, ``nuts_init="svi"`` (default) starts each chain at a different draw of an SVI fit of
    ``steps`` steps (``"prior"``: at a draw from the prior); SVI's Adam step size decays from ``lr`` to
    ``lr_end`` (:data:`TAKE_STEPS`; ``lr_end=None``: constant), the guide starting at the priors' medians
    (:func:`start_values`); ``dense_mass`` adapts a dense mass matrix
    (a few hundred parameters, strongly correlated through the hidden layer).  Starting from SVI
    draws places the chains in the SVI fit's mode: their r-hat then measures mixing within it, not
    whether other modes of the hidden layer exist.

    ``nuts_hidden="svi"`` (default) holds the hidden layer (``W1``, ``b1``) at the SVI fit's posterior
    mean and runs NUTS on the rest (global level, scales, correlations): a posterior *given* the hidden
    layer, whose r-hat says nothing about the hidden layer's own uncertainty (which the SVI guide
    carries).  It removes hidden-unit symmetry from what NUTS sees.  ``"sample"`` samples everything
    (on EmoDB it never left the maximum tree depth: issue 10 notes).  ``nuts_mass="svi_fixed"``
    (default) keeps the covariance of the SVI draws in unconstrained space as the metric throughout
    (only the step size adapts); ``"svi"`` starts the mass-matrix adaptation there, ``"identity"`` at
    the identity (:func:`_nuts_draws` says why these defaults).
    ``nuts_precision="float64"`` (default) runs NUTS in double precision (``jax.enable_x64``): in float32
    the gradient of the collapsed likelihood is too inexact for long leapfrog trajectories (issue 10 notes).
    ``nuts_chains`` is :func:`~bayes_sfc.inference.nuts.fit_nuts`'s ``chain_method`` (``"parallel"``: one
    chain per device, each at the pace of its own trees; ``"threads"``: the same, one thread per chain); ``nuts_target_accept`` its target acceptance
    probability (the step size's adaptation aims at it).  On EmoDB's default model (2 × (100 + 600), stop 30)
    0.8 gave *longer* trees than the default 0.9: 63.1 leapfrog steps against 47.0, 834 s against 774 s.
    ``pad_to``: :func:`take_shape` of the corpus ``td`` is a part of (a fold's training takes): the fit then
    compiles the programs every fold of that corpus shares (:func:`take_model_data`); the same posterior
    up to rounding and the random streams.
    ``svi_log_ratios`` (SVI only): that many guide draws checked by PSIS, the fit unchanged (``diag["psis"]``:
    :func:`~bayes_sfc.inference.diagnostics.psis_check`); 0 (default): no check.

    Returns
    -------
    post : TakePosterior
    diag : dict
        Settings, timings, and for NUTS divergences, tree depths, and r-hat / bulk
        ESS of the predicted contours; for SVI the ELBO trace.
    """
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    if layout_of(config).outputs != td.layout.outputs:
        raise ValueError(f"TakeConfig.layout {config.layout!r} does not match the data's outputs {td.layout.outputs}")
    data = take_model_data(td, pad_to=pad_to)
    model = partial(take_model, config=config)
    prior_model = partial(take_model, config=config, likelihood=False)
    start = start_values(config, data)
    # what the model reads: the real sizes stay out, so the folds padded to one shape share one compiled loop
    model_data = {k: v for k, v in data.items() if k != "unpadded"}
    k_fit, k_theta = jax.random.split(key)
    t0 = time.perf_counter()
    diag: dict = {"method": method}
    if method == "svi":
        res = fit_svi(model, {"data": model_data}, key=k_fit, steps=steps, lr=lr, lr_end=lr_end, num_draws=num_draws,
                      guide=guide, progress=progress, prior_model=prior_model, init_values=start,
                      log_ratio_draws=svi_log_ratios)
        draws = {k: res.draws[k] for k in model_sites(config)}
        diag.update(settings=res.settings, losses=res.losses, compile_s=res.compile_s, run_s=res.run_s,
                    **({} if res.log_ratios is None else {"psis": psis_check(res.log_ratios)}))
    elif method == "nuts":
        _check_nuts_options(nuts_hidden, nuts_init, nuts_mass, nuts_precision, nuts_target_accept)
        draws = _nuts_draws(model, model_data, key=k_fit, diag=diag, sites=model_sites(config), steps=steps,
                            svi=dict(lr=lr, lr_end=lr_end, prior_model=prior_model, init_values=start),
                            guide=guide, progress=progress, num_warmup=num_warmup, num_samples=num_samples, num_chains=num_chains,
                            max_tree_depth=max_tree_depth, dense_mass=dense_mass, nuts_init=nuts_init,
                            nuts_hidden=nuts_hidden, nuts_mass=nuts_mass, nuts_precision=nuts_precision,
                            nuts_chains=nuts_chains, nuts_target_accept=nuts_target_accept)
    else:
        raise ValueError(f"unknown method {method!r} (svi or nuts)")
    post = _posterior_of(draws, data, td, config, keys=(k_theta, jax.random.fold_in(key, TAKE_SHARE_STREAM)),
                         diag=diag, t0=t0, chains=num_chains if method == "nuts" else 0, neutral_style=neutral_style)
    return post, diag


def _posterior_of(draws: dict, data: dict, td: TakeData, config: TakeConfig, *, keys: tuple, diag: dict, t0: float,
                  chains: int, neutral_style: str) -> TakePosterior:
    """The :class:`TakePosterior` of a fit's (padded) draws of the model sites: θ and the contours (``keys[0]``),
    unpadded; the fit's wall time since ``t0``, the contours and, for ``chains`` > 0 NUTS chains, their
    convergence go into ``diag``; the take shares are drawn with ``keys[1]``."""
    thetas, contours = _theta_and_contours(draws, data, config, keys[0])
    draws, thetas = unpad_sites(draws, data, config), unpad_thetas(thetas, data, config)
    contours = unpad_contours(contours, data, config)
    diag["wall_s"] = time.perf_counter() - t0
    if chains:
        diag.update(contour_convergence(contours, chains))
    all_draws = _stored_draws(draws, thetas, td, config, key=keys[1], diag=diag)
    post = TakePosterior(config=config, draws=all_draws, actors=td.actors, styles=td.styles,
                         sentences=td.sentences, scale=td.scale, neutral_style=neutral_style,
                         inference={k: v for k, v in diag.items() if k != "losses"})
    diag["contours"] = contours
    return post


def _stored_draws(draws: dict, thetas: list, td: TakeData, config: TakeConfig, *, key, diag: dict) -> dict:
    """What a :class:`TakePosterior` keeps of a fit's (unpadded) draws: the stored sites, θ per group and the
    take shares (drawn with ``key``), float32; the Student-t weights' quantiles and the shares' medians go
    into ``diag``."""
    # the training syllables' Student-t weights served θ's conditional; a posterior keeps what predicts new takes
    out = {k: np.asarray(v, np.float32) for k, v in draws.items() if k in stored_sites(config)}
    if has_tails(config):
        # posterior-mean precision weight of the training syllables: the outliers are the smallest
        diag["tail_weight_quantiles"] = {k: [float(q) for q in np.quantile(np.asarray(draws[k]).mean(0),
                                                                           [0.01, 0.5, 0.99])]
                                         for k in tail_sites(config)}
    for (name, _, _), th in zip(layout_of(config).groups, thetas):
        out[f"theta_{name}"] = np.asarray(th, np.float32)
    share = take_share_draws(draws, td, config, key=key)
    if share is not None:
        out["take_share"] = share
        diag["take_share_median"] = [float(v) for v in np.median(share, axis=0)]
    return out


def start_values(config: TakeConfig, data: dict) -> dict:
    """The prior medians of the take model's sites drawn by rejection samplers: AR(1) ``phi_raw`` (Beta(2, 2)),
    the f0-point correlation ``L3`` (LKJ(2): the identity) and the Student-t weights (Gamma(ν/2, ν/2)).

    :func:`~bayes_sfc.inference.svi.fit_svi` starts the guide there (the other sites at the median of 15 prior
    draws), so its compiled initialisation needs none of those samplers.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    lay = layout_of(config)
    eye = jnp.broadcast_to(jnp.eye(3), (data["n_styles"], 3, 3)) if config.corr_by_style else jnp.eye(3)
    out = {"phi_raw": jnp.full(len(lay.groups), 0.5), **({"L3": eye} if lay.correlated else {})}
    for site in tail_sites(config):
        half = 0.5 * tail_df(config, site)
        out[site] = jnp.full(data[f"n_{site}"], float(gamma.median(half, scale=1.0 / half)))
    return out


#: SVI draws whose covariance (in NUTS's unconstrained space, given the hidden layer NUTS holds) is NUTS's metric
#: (``nuts_mass="svi"`` / ``"svi_fixed"``).  The default model's NUTS samples ~1100 dimensions (733 of them the
#: rhythm syllables' Student-t weights): a sample covariance of 1000 draws is then nearly singular, and the
#: trees follow its noise.  On EmoDB (40 + 60 draws per chain, scratch, issue 10 notes) the mean tree was 153
#: leapfrog steps with 1000 draws and the marginal covariance, 95 with the covariance given the hidden layer,
#: 38 with 8000 draws given it.
NUTS_METRIC_DRAWS = 20000


def _check_nuts_options(nuts_hidden: str, nuts_init: str, nuts_mass: str, nuts_precision: str,
                        nuts_target_accept: float = 0.9) -> None:
    """ValueError for an unknown NUTS option of :func:`fit_take`, before any fitting starts."""
    if nuts_hidden not in ("sample", "svi"):
        raise ValueError(f"nuts_hidden must be 'sample' or 'svi', got {nuts_hidden!r}")
    if nuts_init not in ("svi", "prior"):
        raise ValueError(f"nuts_init must be 'svi' or 'prior', got {nuts_init!r}")
    if nuts_mass not in ("svi", "svi_fixed", "identity"):
        raise ValueError(f"nuts_mass must be 'svi', 'svi_fixed' or 'identity', got {nuts_mass!r}")
    if nuts_mass != "identity" and nuts_init != "svi" and nuts_hidden != "svi":
        raise ValueError(f"nuts_mass={nuts_mass!r} needs an SVI fit (nuts_init='svi' or nuts_hidden='svi')")
    if nuts_precision not in ("float64", "float32"):
        raise ValueError(f"nuts_precision must be 'float64' or 'float32', got {nuts_precision!r}")
    if not 0.0 < nuts_target_accept < 1.0:
        raise ValueError(f"nuts_target_accept must be in (0, 1), got {nuts_target_accept!r}")


def _nuts_draws(model, data: dict, *, key, diag: dict, sites: tuple, steps: int, svi: dict, guide, progress: bool,
                num_warmup: int, num_samples: int, num_chains: int, max_tree_depth: int, dense_mass: bool,
                nuts_init: str, nuts_hidden: str, nuts_mass: str, nuts_precision: str,
                nuts_chains: str = "vectorized", nuts_target_accept: float = 0.9) -> dict:
    # over 60 lines: a 14-line docstring and a 6-line comment on float64; the body (~40 lines) is one SVI fit, then NUTS from it
    """NUTS draws of every site of the collapsed take model (the options of :func:`fit_take`).

    An SVI fit first where the chains start at its draws, the hidden layer is held at its mean, or the
    mass matrix starts at its covariance; ``svi`` holds its
    :func:`~bayes_sfc.inference.svi.fit_svi` options ``lr``, ``lr_end``, ``prior_model``.  Records the sampler's statistics in ``diag``.

    :func:`fit_take`'s NUTS defaults are the first settings under which NUTS converged on EmoDB's predicted
    contours (with ``TakeConfig(scale_prior="lognormal", sd_centring="residuals")``).  A dense matrix
    re-estimated from numpyro's first short warm-up window (25 draws for a few hundred dimensions) is
    nearly singular: on EmoDB the trees went from 31 leapfrog steps under the SVI metric to the maximum
    (255) right after that window (issue 10 notes).  The fixed metric is the covariance of
    :data:`NUTS_METRIC_DRAWS` SVI draws given the held hidden layer.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp
    from numpyro.handlers import condition
    from numpyro.infer.util import unconstrain_fn

    init, fixed, sampled, nuts_model, k_fit = None, {}, sites, model, key
    if nuts_init == "svi" or nuts_hidden == "svi":
        k_svi, k_fit = jax.random.split(key)
        sv = fit_svi(model, {"data": data}, key=k_svi, steps=steps, **svi,
                     num_draws=max(num_chains, NUTS_METRIC_DRAWS if (nuts_hidden == "svi" or nuts_mass != "identity") else 0),
                     guide=guide, progress=progress)
        diag["svi_init_s"] = sv.compile_s + sv.run_s
    # NUTS needs the potential's gradient to be exact to well below its energy-error tolerance; in float32
    # the collapsed likelihood (Kalman filter, then uᵀQ⁻¹u − log det terms that cancel to a few units out
    # of ~10⁵) is not: on EmoDB, leapfrog at step 0.05 under the SVI metric gave energy errors of 1–4 after
    # 4 steps and NaN by 64, and step-size adaptation fell to ~2e-3 (every step at the maximum tree
    # depth).  In float64 the same trajectories stay within 0.1–0.4 at step 0.1 (issue 10 notes).  SVI,
    # a stochastic optimiser, keeps float32.
    with jax.enable_x64(nuts_precision == "float64"):
        if nuts_hidden == "svi":
            fixed = {k: jnp.asarray(np.mean(sv.draws[k], axis=0, dtype=np.float64)) for k in ("W1", "b1")}
            sampled = tuple(k for k in sites if k not in fixed)
            nuts_model = condition(model, data=fixed)
        if nuts_init == "svi":
            per_chain = [unconstrain_fn(nuts_model, (), {"data": data},
                                        {k: jnp.asarray(np.asarray(sv.draws[k][c], np.float64)) for k in sampled})
                         for c in range(num_chains)]
            init = {k: jnp.stack([pc[k] for pc in per_chain]) for k in per_chain[0]}
        imm = None
        if nuts_mass != "identity":
            imm = unconstrained_covariance(nuts_model, {"data": data}, {k: sv.draws[k] for k in sampled},
                                           key=k_svi, dense=dense_mass,
                                           given={k: sv.draws[k] for k in fixed})
        res = fit_nuts(nuts_model, {"data": data}, key=k_fit, num_warmup=num_warmup, num_samples=num_samples,
                       num_chains=num_chains, max_tree_depth=max_tree_depth, dense_mass=dense_mass,
                       init_params=init, inverse_mass_matrix=imm, adapt_mass_matrix=nuts_mass != "svi_fixed",
                       chain_method=nuts_chains, target_accept=nuts_target_accept, progress=progress)
    if imm is not None:
        # how much wider NUTS's posterior is than the SVI covariance it ran under (given the same hidden layer)
        X, names = unconstrained_draws(nuts_model, {"data": data}, res.draws, key=k_fit)
        diag["variance_ratio"] = variance_ratios(X.var(axis=0, ddof=1),
                                                 (np.diag(imm) if np.ndim(imm) == 2 else np.asarray(imm)) - 1e-6,
                                                 names)
    n_draws = res.draws["c0"].shape[0]
    st = res.sample_stats
    diag.update(precision=nuts_precision, hidden=nuts_hidden, mass=nuts_mass, settings=res.settings,
                divergences=int(np.sum(st["diverging"])), mean_steps=float(np.mean(st["num_steps"])),
                max_steps=int(np.max(st["num_steps"])),
                at_max_depth=float(np.mean(st["num_steps"] >= 2 ** max_tree_depth - 1)))
    return {k: (np.broadcast_to(np.asarray(fixed[k]), (n_draws,) + fixed[k].shape) if k in fixed else res.draws[k])
            for k in sites}


def contour_convergence(contours: np.ndarray, num_chains: int) -> dict:
    """Split r-hat and bulk ESS of the predicted contours (draws in chain order, (chains·n, values)).

    Values that do not vary over the draws (e.g. a fixed offset) are left out.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    from numpyro.diagnostics import effective_sample_size, split_gelman_rubin

    c = contours.reshape(num_chains, -1, contours.shape[-1])
    ok = np.std(c, axis=(0, 1)) > 1e-9
    rh = np.asarray(split_gelman_rubin(c[..., ok]))
    ess = np.asarray(effective_sample_size(c[..., ok]))
    return dict(rhat_max=float(np.max(rh)), rhat_q99=float(np.quantile(rh, 0.99)),
                ess_bulk_min=float(np.min(ess)), ess_bulk_q01=float(np.quantile(ess, 0.01)),
                n_contour_values=int(ok.sum()))
