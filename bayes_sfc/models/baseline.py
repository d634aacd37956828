"""The article's deterministic method, kept alive as the baseline (SPEC §1, §2).

One MLP per (actor, style, feature group): independent networks with the same
inputs (position ramps, :mod:`bayes_sfc.features.ramps`) and layout as the
Bayesian generators (``R → H = 17`` logistic units ``→ D``; see
:func:`bayes_sfc.models.generators.hidden_features` / ``contour_mean``), fitted
to a point estimate.

Training
--------
Objective of network ``(k, g)``: the masked mean squared error of its
standardised values plus an L2 weight decay ``λ · (‖W1‖² + ‖V_w‖²)`` on the
input and output weights (biases are not decayed), with
``λ = DEFAULT_WEIGHT_DECAY = 1e-4``: small, as the article (SNNS, no stated
regulariser) implies.  On a noise-free toy (a sine of the relative position,
30–40 syllables per network) it costs ≈ 3 % of the amplitude in RMSE.  The
objective of all ``K × G`` networks is the **sum** of their objectives, and
Adam is element-wise, so the networks are trained independently — exactly as
if one at a time — but as one vectorised problem, compiled once.

Measured on EmoDB (4 folds holding out whole sentences, 3000 steps, raw-unit
RMSE melody st / rhythm C / energy dB): with ``λ = 1e-4`` the networks
overfit — held-out 5.39 / 0.96 / 9.21 against 3.74 / 0.52 / 5.22 for the
per-group constant mean — and the result depends on the step count (1000
steps: 4.64 / 0.73 / 6.64).  ``λ = 1e-2``–``3e-2`` gives the lowest held-out
error (3.73–3.76 / 0.52 / 5.04–5.13), no longer depends on the steps, but
flattens the contours to little more than the group means.  Pass
``weight_decay=1e-2`` for such a regularised baseline.

Optimiser: Adam written out in ``jnp`` (a dozen lines, :func:`_adam_step`)
rather than ``numpyro.optim.Adam``: the state is a plain pytree of arrays that
``jax.lax.scan`` carries without wrapping, there is no dependence on the
internals of ``jax.example_libraries`` that numpyro's optimisers wrap, and the
update rule is visible here.  Full-batch steps run inside ``jax.lax.scan`` in
chunks of :data:`CHUNK` steps (one compile; a tqdm bar per chunk with
``progress=True``).  Weights start random from an explicit PRNG key (zeros
would leave all hidden units identical forever).

After fitting
-------------
- ``resid_sd[k, g, d]``: root mean square training residual in raw units
  (st, C, dB), for a Gaussian predictive distribution / CRPS; it is also the
  training RMSE.
- The article's GV as a **point Gaussian**: ``gv_mean``/``gv_var`` of the log
  utterance variances of each (k, g, d), from
  :func:`bayes_sfc.models.gv.utterance_variances`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from tqdm.auto import tqdm

from ..errors import UnknownStyleError
from ..features.ramps import ramps
from ..jaxconfig import configured_jax as _jax   # _jax(): JAX, configured first
from ..records import check_shapes, pack, unpack
from .data import GeneratorData, Scaler
from .generators import contour_mean, hidden_features
from .gv import gv_equalise, utterance_variances

__all__ = ["DEFAULT_WEIGHT_DECAY", "CHUNK", "BaselineModel", "fit_baseline", "baseline_predict",
           "baseline_to_arrays", "baseline_from_arrays"]

DEFAULT_WEIGHT_DECAY = 1e-4
HIDDEN = 17
CHUNK = 250
ADAM_B1, ADAM_B2, ADAM_EPS = 0.9, 0.999, 1e-8


@dataclass(frozen=True)
class BaselineModel:
    """A fitted deterministic baseline (numpy arrays only).

    Attributes
    ----------
    W1 : (K, G, R, H)
    b1 : (K, G, H)
    V : (K, G, H+1, D)
        Output layer, bias as last row; maps to **standardised** values.
    resid_sd : (K, G, D)
        RMS training residual, raw units (NaN where an output does not exist or
        has no observation).
    gv_mean, gv_var : (K, G, D)
        Mean and variance (``ddof=1``; 0 with a single utterance) of the log
        raw-unit utterance variances (NaN without any utterance).
    scaler : Scaler
    keys : list of (actor, style)
        The group of each ``k``.
    group_names : tuple of str
        Feature groups (melody, rhythm, energy…).
    out_mask : (G, D) bool
    config : dict
        ``hidden``, ``steps``, ``lr``, ``weight_decay``, ``chunk``.
    info : dict
        ``compile_s``, ``run_s`` (training steps after compile), ``final_loss``.
    losses : (steps,)
        Summed objective per step.
    """

    W1: np.ndarray
    b1: np.ndarray
    V: np.ndarray
    resid_sd: np.ndarray
    gv_mean: np.ndarray
    gv_var: np.ndarray
    scaler: Scaler
    keys: list
    group_names: tuple
    out_mask: np.ndarray
    config: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    losses: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def actors(self) -> tuple[str, ...]:
        return tuple(sorted({a for a, _ in self.keys}))

    @property
    def styles(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(s for _, s in self.keys))

    def group_of(self, actor: str, style: str) -> int:
        """Index ``k`` of (actor, style); raises :class:`UnknownStyleError` when it was not trained."""
        for k, key in enumerate(self.keys):
            if key == (actor, style):
                return k
        raise UnknownStyleError(None, f"the baseline has no generator for actor {actor!r} and style {style!r}; "
                                      f"known actors: {', '.join(self.actors)}; "
                                      f"known styles: {', '.join(self.styles)}")


# --------------------------------------------------------------------------- training

def _init_params(key, K: int, G: int, R: int, H: int, D: int):
    """Random initial weights (jitted by the caller: one compile instead of one per operation)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    k1, k2, k3 = jax.random.split(key, 3)
    return {"W1": jax.random.normal(k1, (K, G, R, H)),
            "b1": jax.random.normal(k2, (K, G, H)),
            "V": jax.random.normal(k3, (K, G, H + 1, D)) / np.sqrt(H)}


def _predict_std(params, X):
    return contour_mean(hidden_features(X, params["W1"], params["b1"]), params["V"])


def _objective(params, X, Y, W, inv_count, weight_decay):
    """Sum over networks of (masked MSE + weight decay)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    err = (_predict_std(params, X) - Y) ** 2 * W                 # (K, N, G, D)
    mse = err.sum(axis=(1, 3)) * inv_count                      # (K, G)
    l2 = (params["W1"] ** 2).sum(axis=(2, 3)) + (params["V"][:, :, :-1] ** 2).sum(axis=(2, 3))
    return jnp.sum(mse + weight_decay * l2)


def _adam_step(params, m, v, grads, t, lr):
    """One Adam update (Kingma & Ba 2015, bias-corrected); ``t`` counts from 1."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    m = jax.tree.map(lambda a, g: ADAM_B1 * a + (1 - ADAM_B1) * g, m, grads)
    v = jax.tree.map(lambda a, g: ADAM_B2 * a + (1 - ADAM_B2) * g * g, v, grads)
    c1 = 1 - ADAM_B1 ** t
    c2 = 1 - ADAM_B2 ** t
    params = jax.tree.map(lambda p, a, b: p - lr * (a / c1) / (jax.numpy.sqrt(b / c2) + ADAM_EPS), params, m, v)
    return params, m, v


def _run_chunk(state, X, Y, W, inv_count, lr, weight_decay, total_steps):
    """``CHUNK`` full-batch Adam steps; steps beyond ``total_steps`` leave the state unchanged."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    def body(st, _):
        params, m, v, t = st
        loss, grads = jax.value_and_grad(_objective)(params, X, Y, W, inv_count, weight_decay)
        t1 = t + 1
        p2, m2, v2 = _adam_step(params, m, v, grads, t1.astype(X.dtype), lr)
        live = t1 <= total_steps
        keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(live, a, b), new, old)  # noqa: E731
        return (keep(p2, params), keep(m2, m), keep(v2, v), jnp.where(live, t1, t)), loss

    return jax.lax.scan(body, state, None, length=CHUNK)


def fit_baseline(data: GeneratorData, *, key, steps: int = 3000, lr: float = 0.01,
                 weight_decay: float = DEFAULT_WEIGHT_DECAY, hidden: int = HIDDEN,
                 progress: bool = False) -> BaselineModel:
    # over 60 lines: a 27-line docstring; the body (~35 lines) is the arrays, one compiled step chunk, then named steps (_optimise, _residual_sd, _gv_moments)
    """Fit one MLP per (actor, style, feature group) the article's way.

    Parameters
    ----------
    data : GeneratorData
        Training rows (``M``) and layout; values standardised.
    key : jax PRNG key
        Initial weights (same key ⇒ same weights, bit for bit).
    steps : int
        Full-batch Adam steps (fixed; no early stopping).
    lr : float
        Adam step size.
    weight_decay : float
        L2 coefficient ``λ`` on input and output weights (see module docstring).
    hidden : int
        Hidden units (the article: 17).
    progress : bool
        A tqdm bar advanced per chunk of :data:`CHUNK` steps.

    Returns
    -------
    BaselineModel
        ``info["compile_s"]`` (ahead-of-time compile of the step chunk) and
        ``info["run_s"]`` (all steps) are recorded separately.
    """
    if steps < 1:
        raise ValueError("steps must be at least 1")
    jax = _jax()
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    K, N, R = data.X.shape
    G, D = data.out_mask.shape
    out_mask = np.asarray(data.out_mask, bool)
    Wnp = (np.asarray(data.M, bool) & out_mask[None, None]).astype(np.float32)
    cnt = Wnp.sum(axis=(1, 3))
    X = jnp.asarray(data.X, jnp.float32)
    Y = jnp.asarray(np.where(Wnp > 0, data.Y, 0.0), jnp.float32)
    W = jnp.asarray(Wnp)
    inv_count = jnp.asarray(np.where(cnt > 0, 1.0 / np.maximum(cnt, 1), 0.0), jnp.float32)
    params = jax.jit(_init_params, static_argnums=(1, 2, 3, 4, 5))(key, K, G, R, hidden, D)
    zeros = jax.tree.map(jnp.zeros_like, params)
    state = (params, zeros, jax.tree.map(jnp.zeros_like, params), jnp.asarray(0, jnp.int32))
    args = (X, Y, W, inv_count, jnp.float32(lr), jnp.float32(weight_decay), jnp.asarray(steps, jnp.int32))

    t0 = time.perf_counter()
    chunk = jax.jit(_run_chunk).lower(state, *args).compile()
    compile_s = time.perf_counter() - t0

    params, losses, run_s = _optimise(chunk, state, args, steps=steps, progress=progress)
    params = {k: np.asarray(v, np.float32) for k, v in params.items()}
    resid_sd = _residual_sd(params, X, data, Wnp)
    gv_mean, gv_var = _gv_moments(data, K)
    keys = [(data.actors[a], data.styles[s]) for a, s in zip(data.actor_idx, data.style_idx)]
    return BaselineModel(W1=params["W1"], b1=params["b1"], V=params["V"], resid_sd=resid_sd, gv_mean=gv_mean,
                         gv_var=gv_var, scaler=Scaler(np.asarray(data.scaler.mean, float),
                                                      np.asarray(data.scaler.sd, float)),
                         keys=keys, group_names=tuple(g.name for g in data.groups), out_mask=out_mask,
                         config={"hidden": int(hidden), "steps": int(steps), "lr": float(lr),
                                 "weight_decay": float(weight_decay), "chunk": CHUNK},
                         info={"compile_s": compile_s, "run_s": run_s, "final_loss": float(losses[-1])},
                         losses=losses)


def _optimise(chunk, state, args, *, steps: int, progress: bool):
    """Run the compiled step ``chunk`` until ``steps`` steps: (final params, losses per step, run seconds)."""
    jax = _jax()

    n_chunks = -(-steps // CHUNK)
    bar = None
    if progress:
        bar = tqdm(total=steps, desc="baseline", unit="step")
    losses = []
    t1 = time.perf_counter()
    for i in range(n_chunks):
        state, ls = chunk(state, *args)
        ls = np.asarray(jax.device_get(ls))
        n = min(CHUNK, steps - i * CHUNK)
        losses.append(ls[:n])
        if bar is not None:
            bar.update(n)
            bar.set_postfix(loss=f"{ls[n - 1]:.4f}")
    params = jax.device_get(state[0])
    run_s = time.perf_counter() - t1
    if bar is not None:
        bar.close()
    return params, np.concatenate(losses), run_s


def _residual_sd(params: dict, X, data: GeneratorData, Wnp: np.ndarray) -> np.ndarray:
    """(K, G, D) RMS training residual per (actor, style) group and output, in feature units (NaN: no rows)."""
    jax = _jax()

    pred = np.asarray(jax.device_get(jax.jit(_predict_std)(params, X)), float)
    resid = (pred - np.asarray(data.Y, float)) * data.scaler.sd[None, None]
    wk = Wnp.astype(bool)
    n_obs = wk.sum(axis=1)
    rms = np.sqrt(np.where(wk, resid ** 2, 0.0).sum(axis=1) / np.maximum(n_obs, 1))
    return np.where(n_obs > 0, rms, np.nan)


def _gv_moments(data: GeneratorData, K: int) -> tuple[np.ndarray, np.ndarray]:
    """(K, G, D) mean and variance of the training utterances' log variance per group (the article's GV)."""
    gd = utterance_variances(data)
    onehot = (gd.group[:, None] == np.arange(K)[None]).astype(float)       # (U, K)
    w = onehot[:, :, None, None] * gd.mask[:, None]                         # (U, K, G, D)
    n_u = w.sum(0)
    gv_mean = (w * gd.logv[:, None]).sum(0) / np.maximum(n_u, 1)
    ss = (w * (gd.logv[:, None] - gv_mean[None]) ** 2).sum(0)
    gv_var = np.where(n_u >= 2, ss / np.maximum(n_u - 1, 1), 0.0)
    gv_mean = np.where(n_u > 0, gv_mean, np.nan)
    gv_var = np.where(n_u > 0, gv_var, np.nan)
    return gv_mean, gv_var


# --------------------------------------------------------------------------- prediction

def baseline_predict(model: BaselineModel, n_syllables: int, actor: str, style: str, *,
                     gv: bool = False) -> np.ndarray:
    """The baseline's contours for a sentence of ``n_syllables`` syllables.

    Parameters
    ----------
    model : BaselineModel
    n_syllables : int
        Any length ≥ 1 (the ramps extrapolate to unseen lengths).
    actor, style : str
        A trained (actor, style) pair.
    gv : bool
        Rescale each feature group's contour to the point GV target
        ``exp(gv_mean)`` (:func:`bayes_sfc.models.gv.gv_equalise`; unchanged for
        one syllable or without a GV estimate).

    Returns
    -------
    ndarray (n_syllables, G, D)
        Raw units; NaN for outputs that do not exist (``model.out_mask`` False).

    Raises
    ------
    UnknownStyleError
        The pair was not trained (the message lists the known actors and styles).
    """
    k = model.group_of(actor, style)
    _jax()

    X = ramps(int(n_syllables))[None].astype(np.float32)
    z = np.asarray(contour_mean(hidden_features(X, model.W1[k:k + 1], model.b1[k:k + 1]), model.V[k:k + 1]),
                   float)[0]
    y = model.scaler.inverse(z)
    y = np.where(model.out_mask[None], y, np.nan)
    if gv:
        for g in range(y.shape[1]):
            cols = model.out_mask[g]
            y[:, g, cols] = gv_equalise(y[:, g, cols], np.exp(model.gv_mean[k, g, cols]))
    return y


# --------------------------------------------------------------------------- store

_FORMAT = {"kind": "bayes_sfc.baseline", "version": 1}
_FIELDS = ("W1", "b1", "V", "resid_sd", "gv_mean", "gv_var", "out_mask", "losses")
_KEYS = ("scaler_mean", "scaler_sd", "key_actor", "key_style", "group_names")


def baseline_to_arrays(model: BaselineModel) -> dict[str, np.ndarray]:
    """Plain numpy arrays (no objects: loadable with ``allow_pickle=False``)."""
    arrays = {f: getattr(model, f) for f in _FIELDS}
    arrays.update(scaler_mean=model.scaler.mean, scaler_sd=model.scaler.sd,
                  key_actor=np.array([a for a, _ in model.keys], dtype=str),
                  key_style=np.array([s for _, s in model.keys], dtype=str),
                  group_names=np.array(model.group_names, dtype=str))
    # timings are left out: the same seed must give the same bytes
    info = {k: v for k, v in model.info.items() if k not in ("compile_s", "run_s", "wall_s")}
    return pack("bl", arrays, meta={**_FORMAT, "config": model.config, "info": info}, meta_key="meta")


def baseline_from_arrays(d) -> BaselineModel:
    """Inverse of :func:`baseline_to_arrays` (``d``: a dict or an open ``np.load`` file).

    Raises
    ------
    KeyError
        An array is missing.
    ValueError
        Foreign metadata or shapes that do not fit together.
    """
    a, meta = unpack(d, "bl", _FIELDS + _KEYS, what="baseline", kind=_FORMAT["kind"], meta_key="meta")
    K, G, H1, D = a["V"].shape
    check_shapes(a, {"W1": (K, G, a["W1"].shape[2], H1 - 1), "b1": (K, G, H1 - 1), "resid_sd": (K, G, D),
                     "gv_mean": (K, G, D), "gv_var": (K, G, D), "out_mask": (G, D)}, what="baseline")
    actors = a["key_actor"].astype(str)
    styles = a["key_style"].astype(str)
    if actors.shape != (K,) or styles.shape != (K,):
        raise ValueError("baseline group keys do not match the weights")
    return BaselineModel(W1=a["W1"], b1=a["b1"], V=a["V"], resid_sd=a["resid_sd"], gv_mean=a["gv_mean"],
                         gv_var=a["gv_var"], scaler=Scaler(a["scaler_mean"], a["scaler_sd"]),
                         keys=[(str(x), str(y)) for x, y in zip(actors, styles)],
                         group_names=tuple(str(g) for g in a["group_names"]),
                         out_mask=a["out_mask"].astype(bool), config=dict(meta.get("config", {})),
                         info=dict(meta.get("info", {})), losses=a["losses"])
