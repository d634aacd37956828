"""Global variance (GV) as a posterior distribution (SPEC §1 "Global variance", §2).

Predicted contours are over-smooth.  The article models the utterance-level
variance of each feature as one Gaussian per attitude and rescales a predicted
contour around its utterance mean to that variance.  Here the variance is a
**posterior**: each variant draws its own target.

Data
----
For every training utterance ``u`` and every feature group ``g`` / output ``d``
the variance across its syllables of the **raw** values (semitones², C²,
dB²; the standardisation of :mod:`bayes_sfc.models.data` is undone) over the
observed syllables only, with at least :data:`MIN_SYLLABLES` observed
syllables (else the value is missing).  The variance is the population
variance (``ddof=0``), the same definition :func:`gv_equalise` rescales to, so a
contour equalised to ``v`` has measured variance ``v``.  Its log is modelled.

Model (non-centred, vectorised over groups)
-------------------------------------------
::

    mu0[g,d]          ~ Normal(center[g,d], MU0_SCALE)        global mean log variance
    tau_style[g,d]    ~ HalfNormal(TAU_STYLE_SCALE)
    tau_actor[g,d]    ~ HalfNormal(TAU_ACTOR_SCALE)
    eta[s,g,d], eps[k,g,d] ~ Normal(0, 1)
    mu_style[s]       = mu0 + tau_style · eta[s]               style level
    mu[k]             = mu_style[s_k] + tau_actor · eps[k]     (actor, style) group
    omega[s,g,d]      ~ HalfNormal(1)                          spread of utterances
    logv[u,g,d]       ~ Normal(mu[k_u], omega[s_u])            masked

``center`` is the data's mean log variance per (g, d) (passed in, so the prior
is weakly informative on the right scale whatever the units).  A new actor (or
an (actor, style) pair that was not trained) is predicted from the style level
with a fresh ``eps``.  The posterior has no label-switching symmetry, so the
r-hat of ``mu`` is a meaningful convergence check.

The model has four latent sample sites (``mu0``, ``tau``, ``z`` = all the
standard-normal offsets, ``omega``): few sites keep the JIT compile short.
"""

from __future__ import annotations

import sys
import time
from typing import NamedTuple

import numpy as np

from ..jaxconfig import configured_jax as _jax   # _jax(): JAX, configured first
from ..records import check_shapes, pack, unpack
from .data import GeneratorData

__all__ = [
    "MIN_SYLLABLES", "GVData", "GVPosterior", "GVFit", "utterance_variances", "gv_model", "fit_gv",
    "group_index", "sample_target_variance", "sample_target_variances", "gv_equalise", "gv_equalise_channels",
    "gv_to_arrays", "gv_from_arrays",
]

#: fewest observed syllables of an utterance for its variance to count
MIN_SYLLABLES = 3
MU0_SCALE = 2.0
TAU_STYLE_SCALE = 1.0
TAU_ACTOR_SCALE = 1.0
OMEGA_SCALE = 1.0
#: largest factor :func:`gv_equalise_channels` stretches a contour by
MAX_GV_SCALE = 3.0
#: relative threshold under which a contour column counts as constant in :func:`gv_equalise`
FLAT_TOL = 1e-12


# --------------------------------------------------------------------------- data

class GVData(NamedTuple):
    """Log utterance variances of the training utterances of a :class:`GeneratorData`.

    Attributes
    ----------
    logv : (U, G, D) float
        log of the raw-unit variance across syllables (0 where missing).
    mask : (U, G, D) bool
        True where ``logv`` is defined (output exists, ≥ MIN_SYLLABLES observed, variance > 0).
    group : (U,) int
        index ``k`` of the utterance's (actor, style) group in the data.
    style : (U,) int
        style index of the utterance (``style_of_group[group]``).
    utt : (U,) int
        utterance index in the feature set.
    n_obs : (U, G, D) int
        observed syllables per utterance and output.
    style_of_group : (K,) int
        style index of each group.
    n_styles : int
    """

    logv: np.ndarray
    mask: np.ndarray
    group: np.ndarray
    style: np.ndarray
    utt: np.ndarray
    n_obs: np.ndarray
    style_of_group: np.ndarray
    n_styles: int


def utterance_variances(data: GeneratorData, *, min_syllables: int = MIN_SYLLABLES) -> GVData:
    """Raw-unit log variance across syllables of every training utterance.

    Parameters
    ----------
    data : GeneratorData
        Rows with ``row_utt >= 0`` are training rows; values are un-standardised
        with ``data.scaler.inverse``.
    min_syllables : int
        Fewest observed syllables for a variance (default :data:`MIN_SYLLABLES`).

    Returns
    -------
    GVData
        Utterances in increasing feature-set index order.
    """
    K, N, G, D = data.Y.shape
    ru = data.row_utt.reshape(-1)
    keep = ru >= 0
    kk = np.repeat(np.arange(K), N)[keep]
    ru = ru[keep]
    raw = data.scaler.inverse(data.Y.reshape(K * N, G, D)[keep])
    obs = data.M.reshape(K * N, G, D)[keep] & np.asarray(data.out_mask, bool)[None]
    utt, inv = np.unique(ru, return_inverse=True)
    U = utt.size
    group = np.zeros(U, dtype=np.int32)
    group[inv] = kk
    w = obs.astype(float)
    x = np.where(obs, raw, 0.0)
    cnt = np.zeros((U, G, D))
    s1 = np.zeros((U, G, D))
    np.add.at(cnt, inv, w)
    np.add.at(s1, inv, x)
    mean = s1 / np.maximum(cnt, 1)
    s2 = np.zeros((U, G, D))
    np.add.at(s2, inv, np.where(obs, (raw - mean[inv]) ** 2, 0.0))
    var = s2 / np.maximum(cnt, 1)
    mask = (cnt >= min_syllables) & (var > 0) & np.isfinite(var)
    logv = np.where(mask, np.log(np.where(mask, var, 1.0)), 0.0)
    style_of_group = np.asarray(data.style_idx, dtype=np.int32)
    return GVData(logv=logv, mask=mask, group=group, style=style_of_group[group], utt=utt.astype(np.int32),
                  n_obs=cnt.astype(np.int32), style_of_group=style_of_group, n_styles=len(data.styles))


# --------------------------------------------------------------------------- model

def gv_model(group, style, style_of_group, mask, *, n_styles: int, center, logv=None):
    """numpyro model of the log utterance variances (see module docstring).

    Parameters
    ----------
    group, style : (U,) int
        (actor, style) group and style of each utterance.
    style_of_group : (K,) int
    mask : (U, G, D) bool
        Which ``logv`` entries are observed.
    n_styles : int
    center : (G, D) float
        Prior centre of ``mu0`` (the data's mean log variance).
    logv : (U, G, D) float or None
        Observations (None: prior predictive).
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp
    import numpyro
    import numpyro.distributions as dist

    K = style_of_group.shape[0]
    G, D = mask.shape[1:]
    mu0 = numpyro.sample("mu0", dist.Normal(center, MU0_SCALE).to_event(2))
    scales = jnp.array([TAU_STYLE_SCALE, TAU_ACTOR_SCALE], dtype=mu0.dtype)[:, None, None]
    tau = numpyro.sample("tau", dist.HalfNormal(jnp.ones((2, G, D), mu0.dtype)).to_event(3)) * scales
    z = numpyro.sample("z", dist.Normal(0.0, 1.0).expand([n_styles + K, G, D]).to_event(3))
    omega = numpyro.sample("omega", dist.HalfNormal(OMEGA_SCALE).expand([n_styles, G, D]).to_event(3))
    mu_style = numpyro.deterministic("mu_style", mu0[None] + tau[0][None] * z[:n_styles])
    mu = numpyro.deterministic("mu", mu_style[style_of_group] + tau[1][None] * z[n_styles:])
    numpyro.deterministic("tau_actor", tau[1])
    with numpyro.handlers.mask(mask=mask):
        numpyro.sample("obs", dist.Normal(mu[group], omega[style]), obs=logv)


# --------------------------------------------------------------------------- posterior

class GVPosterior(NamedTuple):
    """Posterior draws of the GV model (numpy arrays only: saved with :func:`gv_to_arrays`).

    Attributes
    ----------
    mu : (S, K, G, D)
        mean log variance of each (actor, style) group.
    mu_style : (S, n_styles, G, D)
    tau_actor : (S, G, D)
        spread of actors around the style level (log scale).
    omega : (S, n_styles, G, D)
        spread of utterances around their group's mean (log scale).
    group_actor, group_style : (K,) str
        the (actor, style) key of each group.
    style_names : (n_styles,) str
    style_idx : (K,) int
    out_mask : (G, D) bool
    feature_groups : (G,) str
    """

    mu: np.ndarray
    mu_style: np.ndarray
    tau_actor: np.ndarray
    omega: np.ndarray
    group_actor: np.ndarray
    group_style: np.ndarray
    style_names: np.ndarray
    style_idx: np.ndarray
    out_mask: np.ndarray
    feature_groups: np.ndarray

    @property
    def keys(self) -> list[tuple[str, str]]:
        return [(str(a), str(s)) for a, s in zip(self.group_actor, self.group_style)]

    @property
    def n_draws(self) -> int:
        return int(self.mu.shape[0])


class GVFit(NamedTuple):
    """Result of :func:`fit_gv`: the posterior and its diagnostics."""

    posterior: GVPosterior
    divergences: int
    rhat_mu: np.ndarray      # (K, G, D), NaN for outputs that do not exist
    rhat_mu_max: float
    ess_mu_min: float
    wall_s: float            # MCMC.run incl. compile
    settings: dict


def _nuts_run(key, group, style, style_of_group, mask, center, logv, *, n_styles, num_warmup, num_samples,
              num_chains, target_accept):
    """One NUTS run (fresh MCMC object); jitted as a whole by :func:`fit_gv`."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    from numpyro.infer import MCMC, NUTS

    mcmc = MCMC(NUTS(gv_model, target_accept_prob=target_accept), num_warmup=num_warmup,
                num_samples=num_samples, num_chains=num_chains, chain_method="vectorized", progress_bar=False)
    mcmc.run(key, group, style, style_of_group, mask, n_styles=n_styles, center=center, logv=logv,
             extra_fields=("diverging",))
    return mcmc.get_samples(group_by_chain=True), mcmc.get_extra_fields(group_by_chain=True)["diverging"]


def fit_gv(data: GeneratorData, *, key, num_warmup: int = 500, num_samples: int = 500, num_chains: int = 2,
           target_accept: float = 0.9, gvdata: GVData | None = None) -> GVFit:
    # over 60 lines: a 29-line docstring (timings measured); the body (~40 lines) is one compiled NUTS run and its diagnostics
    """NUTS posterior of the GV model on the training utterances of ``data``.

    The whole run (initialisation, warm-up, sampling) is one ``jax.jit``-ed
    function: numpyro otherwise initialises op by op (≈150 small compiles),
    which doubled the time on EmoDB.  Measured on EmoDB (73 utterances, 14
    groups, 2 shared CPU cores): 500 + 500 draws × 2 chains ≈ 11–15 s with a
    cold compilation cache, ≈ 4–5 s in a new process with JAX's persistent
    cache warm (:mod:`bayes_sfc.jaxconfig`), ≈ 2 s for a rerun in the same
    process; 0–3 divergences of 1000, r-hat of ``mu`` ≤ 1.01.  There is no
    progress bar (the run is a single compiled call).

    Parameters
    ----------
    data : GeneratorData
    key : jax PRNG key
    num_warmup, num_samples, num_chains : int
        NUTS settings; chains run vectorised (``chain_method="vectorized"``).
    target_accept : float
        NUTS target acceptance (0.9: the actor level, with two actors, is a mild funnel).
    gvdata : GVData, optional
        Precomputed :func:`utterance_variances` of ``data``.

    Returns
    -------
    GVFit
        ``posterior`` holds ``num_chains * num_samples`` draws (chains concatenated).
    """
    jax = _jax()
    # lazy: JAX, numpyro and arviz (which imports both) load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import arviz as az
    import jax.numpy as jnp

    gd = utterance_variances(data) if gvdata is None else gvdata
    cnt = gd.mask.sum(0)
    center = np.where(cnt > 0, (gd.logv * gd.mask).sum(0) / np.maximum(cnt, 1), 0.0)
    run = jax.jit(_nuts_run, static_argnames=("n_styles", "num_warmup", "num_samples", "num_chains",
                                              "target_accept"))
    t0 = time.perf_counter()
    samples, diverging = jax.device_get(run(
        key, jnp.asarray(gd.group, jnp.int32), jnp.asarray(gd.style, jnp.int32),
        jnp.asarray(gd.style_of_group, jnp.int32), jnp.asarray(gd.mask), jnp.asarray(center, jnp.float32),
        jnp.asarray(gd.logv, jnp.float32), n_styles=int(gd.n_styles), num_warmup=int(num_warmup),
        num_samples=int(num_samples), num_chains=int(num_chains), target_accept=float(target_accept)))
    wall = time.perf_counter() - t0
    div = int(np.asarray(diverging).sum())
    s = {k: np.asarray(v, dtype=np.float32) for k, v in samples.items()}
    om = np.asarray(data.out_mask, bool)
    if num_chains > 1:
        rhat = np.where(om[None], np.asarray(az.rhat(s["mu"]), float), np.nan)
    else:
        rhat = np.full(s["mu"].shape[2:], np.nan)
    ess = np.where(om[None], np.asarray(az.ess(s["mu"]), float), np.nan)

    def flat(a):
        return a.reshape((-1,) + a.shape[2:])

    keys = [(data.actors[a], data.styles[t]) for a, t in zip(data.actor_idx, data.style_idx)]
    post = GVPosterior(mu=flat(s["mu"]), mu_style=flat(s["mu_style"]), tau_actor=flat(s["tau_actor"]),
                       omega=flat(s["omega"]), group_actor=np.array([a for a, _ in keys], dtype=str),
                       group_style=np.array([t for _, t in keys], dtype=str),
                       style_names=np.array(data.styles, dtype=str),
                       style_idx=np.asarray(data.style_idx, np.int32), out_mask=om,
                       feature_groups=np.array([g.name for g in data.groups], dtype=str))
    finite = np.isfinite(rhat)
    return GVFit(posterior=post, divergences=div, rhat_mu=rhat,
                 rhat_mu_max=float(rhat[finite].max()) if finite.any() else float("nan"),
                 ess_mu_min=float(np.nanmin(ess)), wall_s=wall,
                 settings={"method": "nuts", "num_warmup": int(num_warmup), "num_samples": int(num_samples),
                           "num_chains": int(num_chains), "target_accept": float(target_accept),
                           "n_utterances": int(gd.utt.size)})


def group_index(post: GVPosterior, actor: str, style: str) -> int | None:
    """Index of the (actor, style) group in ``post``, or None when it was not trained."""
    for k, key in enumerate(post.keys):
        if key == (actor, style):
            return k
    return None


def _style_check(post: GVPosterior, style_index: int, group_index: int | None) -> None:
    n_styles = post.mu_style.shape[1]
    if not 0 <= int(style_index) < n_styles:
        raise IndexError(f"style_index {style_index} out of range (0..{n_styles - 1})")
    if group_index is not None:
        if not 0 <= int(group_index) < post.mu.shape[1]:
            raise IndexError(f"group_index {group_index} out of range (0..{post.mu.shape[1] - 1})")
        if int(post.style_idx[group_index]) != int(style_index):
            raise ValueError(f"group {group_index} has style index {int(post.style_idx[group_index])}, "
                             f"not {style_index}")


def sample_target_variances(post: GVPosterior, n: int, *, style_index: int, group_index: int | None = None,
                            key) -> np.ndarray:
    """``n`` posterior-predictive draws of the target variance, (n, G, D) raw units.

    Draw ``i`` uses the ``i``-th key of ``jax.random.split(key, n)`` exactly as
    :func:`sample_target_variance` would, so
    ``sample_target_variances(p, n, key=k)[i] == sample_target_variance(p, key=split(k, n)[i])``.

    Parameters
    ----------
    post : GVPosterior
    n : int
    style_index : int
        Index into ``post.style_names``.
    group_index : int or None
        The trained (actor, style) group (see :func:`group_index`); None for a
        new actor or an untrained pair: its mean is drawn around the style
        level, ``mu_style + tau_actor · N(0, 1)``.
    key : jax PRNG key

    Returns
    -------
    ndarray (n, G, D) float64
        Variances; NaN for outputs that do not exist (``post.out_mask`` False).
    """
    _style_check(post, style_index, group_index)
    return _draw(post, _jax().random.split(key, n), style_index, group_index)


def sample_target_variance(post: GVPosterior, *, style_index: int, group_index: int | None = None,
                           key) -> np.ndarray:
    """ONE posterior-predictive draw of the target variance, (G, D) raw units.

    Picks a posterior draw, takes the group's ``mu`` (or, for ``group_index=None``,
    ``mu_style + tau_actor · z`` with a fresh standard normal ``z``), draws
    ``logv* ~ N(mu, omega[style])`` and returns ``exp(logv*)``.  The same key
    gives the same bytes.  See :func:`sample_target_variances` for parameters.
    """
    _style_check(post, style_index, group_index)
    return _draw(post, key[None], style_index, group_index)[0]


def _draw(post: GVPosterior, keys, style_index: int, group_index: int | None) -> np.ndarray:
    jax = _jax()
    G, D = post.out_mask.shape
    S = post.n_draws

    def one(k):
        k1, k2, k3 = jax.random.split(k, 3)
        return (jax.random.randint(k1, (), 0, S), jax.random.normal(k2, (G, D)), jax.random.normal(k3, (G, D)))

    idx, za, zo = jax.device_get(jax.vmap(one)(keys))
    idx = np.asarray(idx)
    za, zo = np.asarray(za, float), np.asarray(zo, float)
    s = int(style_index)
    if group_index is None:
        mu = post.mu_style[idx, s].astype(float) + post.tau_actor[idx].astype(float) * za
    else:
        mu = post.mu[idx, int(group_index)].astype(float)
    logv = mu + post.omega[idx, s].astype(float) * zo
    return np.where(post.out_mask[None], np.exp(logv), np.nan)


# --------------------------------------------------------------------------- equalisation

def gv_equalise_channels(contour, target_var, *, points: int = 1, max_scale: float = MAX_GV_SCALE):
    """GV equalisation per *channel*: the ``points`` stylisation columns of a channel share one factor.

    Columns ``[c*points, (c+1)*points)`` belong to channel ``c`` (melody: one
    channel, its 20/50/80 % points).  Each column is centred on its own mean and
    all of a channel's columns are scaled by one factor,
    ``sqrt(Σ v*_d / Σ var(c_d))`` over the channel's columns, so the shape inside
    a syllable is kept (per-column factors would give implausible V shapes inside
    one nucleus).  The factor is capped at ``max_scale``: a GV target far beyond
    the predicted contour's own range would turn a gentle slope into jumps.
    Columns with fewer than 2 rows or a non-finite target are left unchanged.
    """
    c = np.asarray(contour, dtype=float)
    v = np.asarray(target_var, dtype=float)
    n, D = c.shape
    out = c.copy()
    if n < 2:
        return out
    mean = c.mean(0)
    var = c.var(0)
    for ch in range(D // points):
        cols = slice(ch * points, (ch + 1) * points)
        vt, vc = v[cols], var[cols]
        if not np.all(np.isfinite(vt)) or vc.sum() <= FLAT_TOL * (1.0 + np.sum(mean[cols] ** 2)):
            continue
        k = min(float(np.sqrt(vt.sum() / vc.sum())), max_scale)
        out[:, cols] = mean[cols] + (c[:, cols] - mean[cols]) * k
    return out


def gv_equalise(contour, target_var, *, mask=None):
    """Rescale each column of one utterance's contour to a target variance.

    ``out = mean + (c - mean) · sqrt(v* / var(c))`` per column ``d``, with the
    mean and population variance (``ddof=0``) over the observed rows.  A column
    is left unchanged when it has fewer than 2 observed rows, when its variance
    is ≈ 0 (``var <= FLAT_TOL · (1 + mean²)``: nothing to stretch) or when the
    target is not a finite positive number (e.g. NaN for an output that does
    not exist).  Unobserved rows (``mask`` False) are rescaled with the same
    factor but do not enter the statistics; NaN there stays NaN.

    Parameters
    ----------
    contour : (n, D) array (numpy or jax)
        Raw values of one utterance and feature group.
    target_var : (D,) array
        Target variances, raw units squared.
    mask : (n, D) bool array, optional
        Observed rows (default: all finite values).

    Returns
    -------
    (n, D) array of the same kind (numpy in, numpy out; jnp in, jnp out).
    """
    jax = sys.modules.get("jax")
    if jax is not None and isinstance(contour, jax.Array):   # also true for tracers under jit
        # lazy: JAX is already loaded here (the input is a JAX array); this function never imports it first
        import jax.numpy as xp
        c = contour
    else:
        xp = np
        c = np.asarray(contour, dtype=float)
    v = xp.asarray(target_var, dtype=c.dtype)
    m = xp.isfinite(c) if mask is None else (xp.asarray(mask, dtype=bool) & xp.isfinite(c))
    w = m.astype(c.dtype)
    cnt = w.sum(0)
    x0 = xp.where(m, c, 0.0)
    mean = x0.sum(0) / xp.maximum(cnt, 1.0)
    var = (xp.where(m, (c - mean) ** 2, 0.0)).sum(0) / xp.maximum(cnt, 1.0)
    ok = (cnt >= 2) & (var > FLAT_TOL * (1.0 + mean ** 2)) & xp.isfinite(v) & (v > 0)
    scale = xp.sqrt(xp.where(ok, v, 1.0) / xp.where(ok, var, 1.0))
    return xp.where(ok[None], mean + (c - mean) * scale, c)


# --------------------------------------------------------------------------- store

_FORMAT = {"kind": "bayes_sfc.gv", "version": 1}
_ARRAY_FIELDS = ("mu", "mu_style", "tau_actor", "omega", "group_actor", "group_style", "style_names",
                 "style_idx", "out_mask", "feature_groups")


def gv_to_arrays(post: GVPosterior) -> dict[str, np.ndarray]:
    """Plain numpy arrays (str, bool, int, float; no objects) for an ``npz`` file."""
    return pack("gv", {f: getattr(post, f) for f in _ARRAY_FIELDS}, meta=_FORMAT)


def gv_from_arrays(d) -> GVPosterior:
    """Inverse of :func:`gv_to_arrays` (``d``: a dict or an open ``np.load`` file).

    Raises
    ------
    KeyError
        An array is missing.
    ValueError
        Shapes that do not fit together.
    """
    a, _ = unpack(d, "gv", _ARRAY_FIELDS, what="GV posterior", kind=_FORMAT["kind"], version=_FORMAT["version"])
    for f in ("group_actor", "group_style", "style_names", "feature_groups"):
        a[f] = a[f].astype(str)
    a["out_mask"] = a["out_mask"].astype(bool)
    a["style_idx"] = a["style_idx"].astype(np.int32)
    S, K, G, D = a["mu"].shape
    n_st = a["style_names"].shape[0]
    expect = {"mu_style": (S, n_st, G, D), "tau_actor": (S, G, D), "omega": (S, n_st, G, D),
              "group_actor": (K,), "group_style": (K,), "style_idx": (K,), "out_mask": (G, D),
              "feature_groups": (G,)}
    check_shapes(a, expect, what="GV")
    return GVPosterior(**a)
