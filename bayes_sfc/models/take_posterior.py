"""Posterior of the take model and prediction of a take from a neutral input.

:class:`TakePosterior` holds numpy draws of the sampled sites (hidden layer,
global level, scales) and, per draw, one exact draw ``theta_<group>`` of every
style's output layer from its Gaussian conditional
(:func:`bayes_sfc.models.take.conditional_theta`).  :func:`predict_take` turns a
neutral input (:class:`~bayes_sfc.models.take_data.TakeInput`) into draws of the
expressive take's values:

- ``kind="mean"``: the contour mean of each draw (a known actor's deviations;
  for a new actor or a new sentence, their prior mean 0) — the posterior mean is
  its average over draws;
- ``kind="line"``: the expected take of *this line* — the contour mean plus a
  fresh sentence × style effect and, for a new actor, fresh actor deviations
  (offset, gain), but no take-level effects or residual: what the takes of a
  new sentence by this speaker would average to.  Its interval is the one a
  known noise-free prototype of a held-out sentence should fall in;
- ``kind="take"``: a whole new take per draw — a fresh sentence × style effect,
  for a new actor fresh actor deviations and sds from the style level, and a
  take-level offset, tempo, f0 range gain and residual path drawn from the
  take's covariance.  These are the variants;
- ``kind="take_no_offset"``: a whole new take without its take-level effects
  (the offset of every group and the f0 range gain set to 0, the residual path
  kept): a take at its line's level.  The interval of a known prototype that is
  noise-free in its take-level effect only (the embedded corpus's voice-quality
  prototypes: a take with its style's tilt but without the take's tilt offset,
  :func:`bayes_sfc.evaluation.voice_eval.prototype_coverage_voice`).

**Control** (``intensity``, ``blend``).  The model's mean of an expressive value
is the neutral's own value plus ``X θ_s`` (design ``X``, output layer ``θ_s`` of
style ``s``), so the style's *departure from neutral* is linear in ``θ_s``:
``intensity`` multiplies ``θ_s`` (and the fresh sentence × style and new-actor
deviations), 0 giving the neutral contour and 1 the style; ``blend`` replaces
``θ_s`` by a convex combination ``Σ_k w_k θ_k`` of the styles' output layers of
the *same* posterior draw (and the take-level sds by the same combination of the
styles' sds).  Both leave the posterior draw, the hidden layer and the random
numbers unchanged, so one key gives comparable takes across intensities and blends.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..errors import UnknownStyleError
from ..jaxconfig import configure
from ..seeds import numpy_rng, subkeys
from .take import TakeConfig, _group_parts, derived, has_tails, layout_of, new_actor_sd, tail_scales, tail_sites
from .take_data import TakeInput

__all__ = ["TakePosterior", "predict_take", "style_weights", "take_shares", "INTENSITY_MAX", "KINDS", "SITES",
           "model_sites", "stored_sites"]

#: what :func:`predict_take` draws (module docstring)
KINDS = ("mean", "line", "take", "take_no_offset")

#: the sampled sites of :func:`bayes_sfc.models.take.take_model`
SITES = ("W1", "b1", "c0", "g0", "V0", "tau_raw", "ls_mu", "ls_tau_raw", "ls_eta", "ls_eps", "phi_raw", "L3")


def stored_sites(config: TakeConfig) -> tuple:
    """The sample sites a posterior stores: :data:`SITES`, less ``L3`` for a layout with no group of three
    outputs (:attr:`~bayes_sfc.models.take.TakeLayout.correlated`)."""
    return SITES if layout_of(config).correlated else tuple(k for k in SITES if k != "L3")


def model_sites(config: TakeConfig) -> tuple:
    """Every sample site of the take model: :func:`stored_sites` (what a posterior stores) and the training
    syllables' Student-t weights (:func:`~bayes_sfc.models.take.tail_sites`; used at fit time only)."""
    return stored_sites(config) + tail_sites(config)


@dataclass
class TakePosterior:
    """Posterior draws of the take model (see :mod:`bayes_sfc.models.take`)."""

    config: TakeConfig
    draws: dict                 # site -> (S, ...), theta_<group> -> (S, n_styles, p_g), take_share -> (S, G)
    actors: tuple
    styles: tuple               # expressive styles
    sentences: tuple
    scale: np.ndarray           # (D,) output scales (D outputs of the config's layout)
    neutral_style: str = "neutral"
    inference: dict = field(default_factory=dict)

    @property
    def num_draws(self) -> int:
        return int(self.draws["c0"].shape[0])

    @property
    def layout(self):
        """The :class:`~bayes_sfc.models.take.TakeLayout` of the model (what it predicts)."""
        return layout_of(self.config)

    def check_style(self, style: str) -> int:
        if style not in self.styles:
            raise UnknownStyleError(None, f"unknown style {style!r}; known styles: {', '.join(self.styles)}")
        return self.styles.index(style)


def _pad(n: int) -> int:
    return max(8, int(np.ceil(n / 8.0)) * 8)


@lru_cache(maxsize=16)
def _predict_fn(config: TakeConfig, A: int, J: int, S: int, n_pad: int, kind: str, shared: bool = False):
    """Jitted, draw-vectorised prediction for one padded length (compiled once per size class); ``shared``:
    the line-level effects come from the line key (:func:`predict_take`'s ``line_key``)."""
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    layout = layout_of(config)

    def one(draw, thetas, share, bk, actor_on, key, w, k, line_key, shared):
        p = derived(draw, config)
        # the draw's key: a new actor's sds, the fresh effects (per group g) and the residual path (per g);
        # with ``shared``, the line's key gives the first two and the line's part of the residual (the same for
        # every draw: one line, one speaker; take_repeats)
        keys = subkeys(key, ("new_actor", "effects", "residual") + (("tail",) if has_tails(config) else ()))
        line = subkeys(line_key, ("new_actor", "effects", "residual"))
        if shared:
            keys = dict(keys, new_actor=line["new_actor"], effects=line["effects"])
        # a new actor: its deviations and sds drawn around the style level; a blend mixes the styles' sds
        sd_new = w @ new_actor_sd(draw, config, jax.random.normal(keys["new_actor"], (A, S, layout.n_sd))[0])
        sd_known = w @ p["sd"][bk["actor"][0]]
        sd = actor_on * sd_known + (1.0 - actor_on) * sd_new
        if kind == "take_no_offset":      # no take-level effects: their sds (after the residual sds) set to 0
            sd = sd.at[layout.n_out:].set(0.0)
        base = dict(bk, sd=sd[None], **_blended_corr(p, config, w, jnp))
        if has_tails(config):     # this take's Student-t weights, drawn afresh (take_model.tail_sites)
            base["tail_sw"] = tail_scales(config, (1, n_pad), lambda g, a, sh: jax.random.gamma(
                jax.random.fold_in(keys["tail"], g), a, sh), jnp)
        outs = []
        for g, (name, d0, Dg) in enumerate(layout.groups):
            b = base
            Xd, _, _, B, mean, var = _group_parts(g, p, b, config, A, J, actor_on=actor_on, sentence_on=0.0)
            th = k * (w @ thetas[g])                                          # style level: blend, intensity
            mu = Xd[0] @ th                                                   # (n·Dg,)
            if kind != "mean":
                q = var.shape[0] // Dg
                t = p["tau"][:, d0:d0 + Dg]                                   # (6, Dg)
                kg = jax.random.split(jax.random.fold_in(keys["effects"], g), 3)
                # fresh sentence × style effect, and for a new actor fresh deviations (offset, gain)
                beta = k * t[5] * jax.random.normal(kg[0], (Dg,))
                dc = k * (1.0 - actor_on) * t[3] * jax.random.normal(kg[1], (Dg,))
                dg = k * (1.0 - actor_on) * t[4] * jax.random.normal(kg[2], (Dg,))
                xc = Xd[0].reshape(n_pad, Dg, Dg * q)[:, jnp.arange(Dg), jnp.arange(Dg) * q + 1]  # (n, Dg)
                mu = mu + (beta + dc + dg * xc).reshape(-1)
            if kind in ("take", "take_no_offset"):
                L = _factor_jax(B[0])
                e = jax.random.normal(jax.random.fold_in(keys["residual"], g), (n_pad * Dg,))
                if shared:       # the line's share of the take covariance, and this take's own (take_repeats)
                    e = (jnp.sqrt(1.0 - share[g]) * jax.random.normal(jax.random.fold_in(line["residual"], g),
                                                                      (n_pad * Dg,)) + jnp.sqrt(share[g]) * e)
                mu = mu + L @ e
            outs.append(mu.reshape(n_pad, Dg))
        return jnp.concatenate(outs, axis=-1)                                 # (n, D) deviation from x̄ + xc

    def f(draws, thetas, shares, bk, actor_on, keys, w, k, line_key):
        return jax.vmap(one, in_axes=(0, 0, 0, None, None, 0, None, None, None, None))(
            draws, thetas, shares, bk, actor_on, keys, w, k, line_key, shared)

    return jax.jit(f)


def _blended_corr(p: dict, config: TakeConfig, w, xp) -> dict:
    """``{"C3": (1, 3, 3)}``: the f0 points' correlation of a style, or the ``w``-weighted mean of the styles'
    (a correlation matrix too), when the model has one per style (``TakeConfig.corr_by_style``); else ``{}``."""
    if not (config.corr_by_style and "L3" in p):
        return {}
    C = p["L3"] @ xp.swapaxes(p["L3"], -1, -2)
    return {"C3": xp.einsum("s,sij->ij", w, C)[None]}


def _factor_numpy(B: np.ndarray) -> np.ndarray:
    """``L`` with ``L Lᵀ = B``: the Cholesky factor, or where ``B`` is numerically not positive definite (a new
    speaker's far-tail sds and Student-t weights: condition numbers past 1e15) the symmetric square root of
    its eigen-decomposition, negative eigenvalues set to 0.  The same draws as before wherever Cholesky works."""
    try:
        return np.linalg.cholesky(B)
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(0.5 * (B + B.T))
        return V * np.sqrt(np.maximum(w, 0.0))


def _factor_jax(B):
    """The jitted twin of :func:`_factor_numpy` (JAX's Cholesky gives NaN instead of raising)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    L = jnp.linalg.cholesky(B)
    # both factorisations, always: this runs under jax.vmap over draws, where a lax.cond on the Cholesky's
    # finiteness would become a select and evaluate both branches anyway
    w, V = jnp.linalg.eigh(0.5 * (B + B.T))
    return jnp.where(jnp.all(jnp.isfinite(L)), L, V * jnp.sqrt(jnp.maximum(w, 0.0)))


#: at most this many draws are predicted with numpy (no compilation: about 4 ms a draw, where one compile of the
#: jitted program costs seconds per size class); more go through one jitted, draw-vectorised program.  The two
#: paths draw different random numbers for the same key, and the choice depends only on the number of draws, so
#: the same call gives the same bytes.
NUMPY_MAX_DRAWS = 256


@lru_cache(maxsize=32)
def _plan_fn(S_all: int, num_draws: int | None, n_keys: int):
    """One compiled program (persistently cached) for the random bookkeeping of :func:`predict_take`.

    From ``key``: ``k_pick, k_draw = subkeys(key, ("pick", "draws"))`` (= ``split(key)``), the draws picked with
    ``choice(k_pick, S_all, (num_draws,))`` (if ``num_draws``) and the per-draw
    keys ``fold_in(k_draw, j)``, ``j < n_keys``.  The same bits as the eager
    calls one by one, in one program instead of about ten (each costs a trace
    and a cache look-up in a fresh process).
    """
    configure()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    def f(key):
        k = subkeys(key, ("pick", "draws"))     # which posterior draws; one key per draw (fold_in of its index)
        k_pick, k_draw = k["pick"], k["draws"]
        idx = (jnp.zeros(0, jnp.int32) if num_draws is None
               else jax.random.choice(k_pick, S_all, (num_draws,), replace=num_draws > S_all))
        keys = jax.vmap(lambda j: jax.random.fold_in(k_draw, j))(jnp.arange(n_keys, dtype=jnp.uint32))
        return idx, keys

    return jax.jit(f)


def _predict_numpy(post: TakePosterior, idx, bk: dict, known: bool, kind: str, seeds: np.ndarray, w: np.ndarray,
                   k: float, line_seed=None, share=None) -> np.ndarray:
    """The numpy twin of :func:`_predict_fn` (same model code, ``xp=numpy``); ``seeds`` (S', 2): per-draw keys;
    ``line_seed``: the line key's words, from which every draw takes the same line-level numbers; ``share``
    (S', 3): the draws' take shares."""
    A, J, S = len(post.actors), len(post.sentences), len(post.styles)
    out = []
    for j, i in enumerate(idx):
        rng = numpy_rng(seeds[j])      # = default_rng of the draw key's words
        # the line-level numbers (a new speaker's sds and deviations, the sentence × style effect): from the
        # line's generator, restarted for every draw so that all draws share them; the residual from the draw's
        line = rng if line_seed is None else numpy_rng(line_seed)
        draw = {k: np.asarray(post.draws[k][i], float) for k in stored_sites(post.config)}
        p = derived(draw, post.config, xp=np)
        sd_new = w @ new_actor_sd(draw, post.config, line.standard_normal((A, S, post.layout.n_sd))[0], xp=np)
        on = float(known)
        sd = on * (w @ p["sd"][int(bk["actor"][0])]) + (1.0 - on) * sd_new
        if kind == "take_no_offset":      # no take-level effects: their sds (after the residual sds) set to 0
            sd = np.concatenate([sd[:post.layout.n_out], np.zeros(sd.size - post.layout.n_out)])
        base = dict(bk, sd=sd[None], **_blended_corr(p, post.config, w, np))
        if has_tails(post.config):     # this take's Student-t weights (take_model.tail_sites)
            base["tail_sw"] = tail_scales(post.config, (1, bk["P"].shape[1]),
                                          lambda g, a, sh: rng.standard_gamma(a, sh), np)
        parts = []
        for g, (name, d0, Dg) in enumerate(post.layout.groups):
            Xd, _, _, B, _, var = _group_parts(g, p, base, post.config, A, J, actor_on=on,
                                               sentence_on=0.0, xp=np)
            mu = Xd[0] @ (k * (w @ np.asarray(post.draws[f"theta_{name}"][i], float)))
            if kind != "mean":
                q = var.shape[0] // Dg
                t = p["tau"][:, d0:d0 + Dg]
                n_pad = Xd.shape[1] // Dg
                xc = Xd[0].reshape(n_pad, Dg, Dg * q)[:, np.arange(Dg), np.arange(Dg) * q + 1]
                beta = k * t[5] * line.standard_normal(Dg)
                dc = k * (1.0 - on) * t[3] * line.standard_normal(Dg)
                dg = k * (1.0 - on) * t[4] * line.standard_normal(Dg)
                mu = mu + (beta + dc + dg * xc).reshape(-1)
            if kind in ("take", "take_no_offset"):
                e = rng.standard_normal(B.shape[-1])
                if line_seed is not None:     # the line's share of the take covariance, and this take's own
                    r = float(share[j, g])
                    e = np.sqrt(1.0 - r) * line.standard_normal(B.shape[-1]) + np.sqrt(r) * e
                mu = mu + _factor_numpy(B[0]) @ e
            parts.append(mu.reshape(-1, Dg))
        out.append(np.concatenate(parts, axis=-1))
    return np.stack(out)


def style_weights(post: TakePosterior, *, style: str | None = None, blend=None) -> np.ndarray:
    """The weight of every style of ``post`` (n_styles,): one style, or a blend of several.

    Parameters
    ----------
    post : TakePosterior
    style : str, optional
        One style (weight 1); used when ``blend`` is None.
    blend : mapping of str to float, optional
        Style -> weight, weights >= 0 and not all 0; they are normalised to sum
        to 1 (``{"doubtful": 3, "ironic": 1}`` is a 0.75 / 0.25 blend).

    Returns
    -------
    numpy.ndarray

    Raises
    ------
    UnknownStyleError
        A style the model does not know (the message lists the known ones).
    ValueError
        Negative, non-finite or all-zero weights, or neither ``style`` nor ``blend``.
    """
    w = np.zeros(len(post.styles))
    if blend is None:
        if style is None:
            raise ValueError("give a style or a blend")
        w[post.check_style(style)] = 1.0
        return w
    for name, x in dict(blend).items():
        x = float(x)
        if not np.isfinite(x) or x < 0:
            raise ValueError(f"blend weight of {name!r} must be a finite number >= 0, got {x}")
        w[post.check_style(name)] += x
    if w.sum() <= 0:
        raise ValueError("blend weights are all 0")
    return w / w.sum()


#: the largest ``intensity`` :func:`predict_take` accepts (beyond it the take leaves what the styles were fitted on)
INTENSITY_MAX = 1.5


def predict_take(post: TakePosterior, inp: TakeInput, *, actor: str | None, style: str | None, key,
                 kind: str = "mean", draw_indices=None, num_draws: int | None = None, intensity: float = 1.0,
                 blend=None, line_key=None) -> np.ndarray:
    # over 60 lines: a 51-line docstring (every keyword and the units); the body (~20 lines) is checks, the draw plan (_draw_plan), and the prediction (_predict_deviations)
    """Draws (S', n, D) of an expressive take of ``style`` from the neutral input ``inp``.

    Parameters
    ----------
    post : TakePosterior
    inp : TakeInput
        The neutral take (:func:`bayes_sfc.models.take_data.take_input`).
    actor : str or None
        A training actor; None (or an actor unknown to the model) predicts a new
        speaker from the style level.
    style : str or None
        Target style (None when ``blend`` is given).
    key : jax PRNG key
    kind : {"mean", "line", "take", "take_no_offset"}
        Contour means, the expected take of this line (:data:`KINDS`), whole new takes (module docstring),
        or whole new takes without their take-level effects (the take offset of every group and the f0
        range gain; the residual path kept): a take at its line's level.
    draw_indices : sequence of int, optional
        Posterior draws to use (default all, or ``num_draws`` resampled with ``key``).
    num_draws : int, optional
    intensity : float
        Scales the style's departure from neutral, 0 … :data:`INTENSITY_MAX`:
        the output layer θ of the style (offset, gain on the neutral contour,
        shape from position, actor deviations) and, for ``kind="take"``, the
        fresh sentence × style effect and new-actor deviations are multiplied by
        it.  The take-level effects and the residual (how one take differs from
        another) keep their sds, so ``intensity=0`` gives the neutral input's own
        values plus take-to-take noise (``kind="mean"``: exactly the neutral values).
    blend : mapping of str to float, optional
        Style -> weight (normalised to sum to 1; :func:`style_weights`).  Within
        each posterior draw, θ is the weighted mean of the styles' θ and the
        take-level sds the weighted mean of the styles' sds: a blend at the
        style level of the posterior, not a mix of finished contours.
    line_key : jax PRNG key, optional
        For ``kind="line"`` or ``"take"``: the key of the *line*.  Every draw then takes the
        line-level random effects from it — the sentence × style effect of the
        (new) sentence, for a new speaker that speaker's deviations and sds, and
        the line's part ``1 − r`` of the take covariance (take effects and
        residual; ``r`` the draw's take share, :mod:`bayes_sfc.models.take_repeats`)
        — so draws made with the same ``line_key`` (in one call or in several,
        e.g. one variant each) are repeated takes of one line by one speaker:
        they differ by their posterior draw and each take's own part ``r``.  Without it (default) each draw has its own: independent
        takes of lines like this one (the marginal predictive, for intervals).

    Returns
    -------
    numpy.ndarray
        Raw model scale (f0 points in semitones re register, ``log(1 + C)``,
        energy dB re register; :func:`bayes_sfc.models.take_data.from_model_scale`
        gives C).  With the same ``key`` and draws, a blend and its styles use
        the same random numbers, so ``kind="mean"`` blends are exactly the
        weighted means of their styles' means.
    """
    configure()
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    w = style_weights(post, style=style, blend=blend)
    intensity = float(intensity)
    if not (0.0 <= intensity <= INTENSITY_MAX):
        raise ValueError(f"intensity must be in [0, {INTENSITY_MAX}], got {intensity}")
    s = int(np.argmax(w))          # the style of the bucket (unused by the prediction: `w` picks θ and sds)
    known = actor is not None and actor in post.actors
    a = post.actors.index(actor) if known else 0
    idx, keys = _draw_plan(post.num_draws, key, draw_indices, num_draws)
    n = inp.x.shape[0]
    n_pad = _pad(n)
    xs = inp.x / post.scale
    bk = _input_bucket(xs, inp.P, n_pad, style=s, actor=a)
    dev = _predict_deviations(post, idx, bk, known=known, kind=kind, keys=keys, w=w, intensity=intensity,
                              line_key=line_key, n_pad=n_pad)[:, :n]               # (S', n, D), model units
    # back to raw units: y = x̄ + xc + deviation, where x̄ is the neutral mean of each group
    return (_neutral_base(xs, post.layout.groups)[None] + dev) * post.scale


def _draw_plan(S_all: int, key, draw_indices, num_draws) -> tuple[np.ndarray, object]:
    """The posterior draws :func:`predict_take` uses (the given ones, all, or ``num_draws`` picked with ``key``)
    and one key per draw (:func:`_plan_fn`)."""
    if draw_indices is not None:
        n_keys, pick = len(draw_indices), None
    else:
        n_keys, pick = (S_all, None) if num_draws is None else (int(num_draws), int(num_draws))
    picked, keys = _plan_fn(S_all, pick, n_keys)(key)
    if draw_indices is not None:
        return np.asarray(draw_indices, int), keys
    return (np.arange(S_all) if num_draws is None else np.asarray(picked)), keys


def _predict_deviations(post: TakePosterior, idx, bk: dict, *, known: bool, kind: str, keys, w, intensity: float,
                        line_key, n_pad: int) -> np.ndarray:
    """The deviations from the neutral base (S', n_pad, D) of draws ``idx``: numpy for a few draws (no
    compilation), one jitted, draw-vectorised program for more (:data:`NUMPY_MAX_DRAWS`)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    if len(idx) <= NUMPY_MAX_DRAWS:
        line_seed = None if line_key is None else np.asarray(line_key)
        return _predict_numpy(post, idx, bk, known, kind, np.asarray(keys), w, intensity, line_seed,
                              take_shares(post)[idx])
    bk = {k: jnp.asarray(v) for k, v in bk.items()}
    draws = {k: jnp.asarray(post.draws[k][idx]) for k in stored_sites(post.config)}
    thetas = [jnp.asarray(post.draws[f"theta_{name}"][idx]) for name, _, _ in post.layout.groups]
    fn = _predict_fn(post.config, len(post.actors), len(post.sentences), len(post.styles), n_pad, kind,
                     line_key is not None)
    shares = jnp.asarray(take_shares(post)[idx], jnp.float32)
    return np.asarray(fn(draws, thetas, shares, bk, float(known), keys, jnp.asarray(w, jnp.float32),
                         jnp.float32(intensity), keys[0] if line_key is None else line_key))


def take_shares(post: TakePosterior) -> np.ndarray:
    """(S, G) take shares of the draws (:mod:`bayes_sfc.models.take_repeats`); 1 (no line part) for a model
    fitted without repeated takes, or saved before the field existed."""
    if "take_share" in post.draws:
        return np.asarray(post.draws["take_share"], float)
    return np.ones((post.num_draws, len(post.layout.groups)))


def _input_bucket(xs: np.ndarray, P_in: np.ndarray, n_pad: int, *, style: int, actor: int) -> dict:
    """The one-take bucket (padded to ``n_pad`` syllables) the prediction reads: the neutral values ``xs``
    (model scale, NaN where unmeasured), the hidden inputs ``P_in``, and the style and actor indices."""
    n, D = xs.shape
    X = np.zeros((1, n_pad, D))
    XM = np.zeros((1, n_pad, D), bool)
    P = np.zeros((1, n_pad, P_in.shape[1]))
    X[0, :n] = np.nan_to_num(xs)
    XM[0, :n] = np.isfinite(xs)
    P[0, :n] = P_in
    row = np.zeros((1, n_pad), bool)
    row[0, :n] = True
    M = np.broadcast_to(row[..., None], (1, n_pad, D))
    # numpy arrays with the dtypes the jitted program takes (no eager JAX op: each would be a compile request)
    bk = {"Y": np.zeros((1, n_pad, D), np.float32), "M": np.array(M), "X": X.astype(np.float32),
          "XM": XM, "P": P.astype(np.float32), "row": row, "style": np.array([style], np.int32),
          "actor": np.array([actor], np.int32), "sentence": np.zeros(1, np.int32)}
    return bk


def _neutral_base(xs: np.ndarray, groups) -> np.ndarray:
    """(n, D) the neutral values, each group's mean where a value is missing (what deviations add to)."""
    base = np.zeros(xs.shape)
    for name, d0, Dg in groups:
        x = xs[:, d0:d0 + Dg]
        ok = np.isfinite(x)
        xbar = float(x[ok].mean()) if ok.any() else 0.0
        base[:, d0:d0 + Dg] = np.where(ok, x, xbar)
    return base
