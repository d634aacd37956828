"""Inter-blink-interval (IBI) model: a posterior per (actor, style), sampled by emcee (SPEC §1, §2).

The article learns "attitude-specific Gaussian models of blinking rates" and
generates blinks by sampling intervals iteratively from the start of the
sentence.  Here the interval distribution of every (actor, style) group has a
**posterior** (emcee, affine-invariant ensemble sampler), and each variant
draws its own parameters.

Interval distribution (``family``)
----------------------------------
``"truncnorm"`` (default)
    ``IBI ~ Normal(mu, sigma)`` truncated to ``IBI > min_interval`` -- the
    article's Gaussian, kept positive; the embedded corpus draws its blinks
    exactly this way (truncated at 0.3 s), so fitting it recovers the known
    truth.  Parameters sampled: ``(log mu, log sigma)``.
``"lognormal"``
    ``log IBI ~ Normal(m, s)``: right-skewed, the usual shape of real
    spontaneous IBIs (long pauses are more frequent than a Gaussian allows).
    Parameters sampled: ``(m, log s)``; ``min_interval`` is not used.

``min_interval`` defaults to 0.2 s, just below the shortest interval the
detector reports (``min_gap`` = 0.25 s in :mod:`bayes_sfc.features.blinks`), so
detected data never fall outside the support; the corpus's 0.3 s truncation
carries almost no probability mass for its means of 1.8-4.2 s either way.

Priors (weakly informative; people blink 10-30 times a minute in conversation):
``log mu ~ N(log 3 s, 1)`` and ``log sigma ~ N(log 1 s, 1)`` for
``truncnorm``; ``m ~ N(log 3 s, 1)`` and ``log s ~ N(log 0.5, 1)`` for
``lognormal``.  By default (``pooling="none"``) groups are independent: each
is a 2-parameter emcee run, which mixes in a few hundred steps.  A full
hierarchical prior would couple all groups into one sampler with a funnel that
emcee's stretch move handles badly; ``pooling="actor"`` is the cheap
alternative, an empirical-Bayes partial pooling: each style's prior is centred
on a pooled fit of all the actor's takes (sd :data:`POOL_SCALE` = 0.5 on the
log scale, widened by the pooled posterior's own spread), so a style with few
blinks borrows the actor's rate (see :func:`fit_blink_posterior`).

Censoring (``first``)
---------------------
A take shows only part of the blink process, so not every interval is observed
whole.  With onsets ``t_1 < … < t_n`` in a take of duration ``T``:

* the intervals ``t_{j+1} − t_j`` are observed: density ``f``;
* after the last blink the next one did not come before the end: survival
  ``S(T − t_n)`` (right-censored);
* the first onset ``t_1`` depends on what the start of the take is:

  ``"renewal"`` (default: the embedded corpus, the article's generator)
      the start of the take acts as a blink: ``t_1`` has density ``f`` and a
      take with no blink has probability ``S(T)``.
  ``"stationary"`` (for real recordings cut out of a longer performance)
      the take starts at an arbitrary moment of a stationary renewal process:
      the time to the first blink has the forward-recurrence density
      ``S(t_1) / E[IBI]`` (it is a censored interval -- the interval that
      straddles the start lasted at least ``t_1`` -- weighted for length-biased
      sampling); a take with no blink has probability
      ``∫_T^∞ S(u) du / E[IBI]``.

Which one fits matters: on 40 simulated takes of 3-10 s (truncated Gaussian,
mean 3 s, sd 1 s) the posterior mean interval was 2.99 ± 0.11 s with the
matching ``"renewal"`` but 3.42 ± 0.17 s with ``"stationary"``; on windows cut
at random out of a long process (80 takes), ``"stationary"`` gave 2.95 ± 0.09 s (the
forward-recurrence time is shorter than an interval: 1.67 s on average here,
so ``"renewal"`` would be biased low).  The default is ``"renewal"`` because
the only blink data of the project, the embedded corpus, are made that way and
because the article's generator samples that way; pass ``first="stationary"``
for detections in real recordings.

:func:`sample_blink_onsets` draws the first interval the same way (the
posterior's ``first`` by default), then interval after interval until the end.

Measured
--------
* FACEGOOD (five takes, 559 s, one actor and "style"): no blink at all (the
  eyelid controls are 0 throughout), so every take is one censored interval.
  ``first="stationary"``: posterior mean interval 167 / 262 / 507 s (5 / 50 /
  95 %), i.e. the prior's tail; the PPC is not in conflict (predicted 0.41-0.45
  blinks per take, P(0) ≈ 0.55-0.59, observed-count mid-quantiles 0.28-0.30,
  p = 1.0, p_total = 0.17).  These data say nothing about blink rates.
* Embedded corpus, 2 sentences (28 takes of ~2-3.5 s, 0-2 detected blinks per
  (actor, style)): ``pooling="none"`` gives posterior means within 0.74
  posterior sd of the truth but wide (log RMSE 0.54: blink-free styles drift to
  ~8 s); ``pooling="actor"`` halves the log RMSE (0.29), all within 1 sd.  PPC
  p = 1.0 for both (observed counts sit closer to the predictive means than
  replicated ones: a wide posterior makes the check conservative).

Reproducibility: the initial walkers come from ``np.random.default_rng`` and
emcee's own generator is seeded, both from ``(seed, actor, style)``
(a :class:`~numpy.random.SeedSequence` of the three: one named stream per
group, whatever the other groups); the same seed gives the same bytes.
:func:`bayes_sfc.inference.fit.fit_model` passes the seed derived from its root
key's ``blinks`` subkey (:func:`bayes_sfc.seeds.numpy_seed`); blink onsets of a
conversion come from the variant's ``blinks`` subkey (``sample_blink_onsets(key=)``).  :func:`fit_blink_posterior` reports the acceptance
fraction and the integrated autocorrelation time of every group and warns when
the post-burn-in chain is shorter than 50 autocorrelation times (emcee's advice).
"""

from __future__ import annotations

import math
import time
import warnings
import zlib
from typing import NamedTuple

import emcee
import numpy as np
from scipy.optimize import minimize
from scipy.special import erfcx, log_ndtr, ndtri

from ..errors import UnknownStyleError
from ..records import pack, unpack
from ..seeds import numpy_rng

__all__ = ["FAMILIES", "FIRST_MODES", "MIN_INTERVAL", "PRIORS", "POOL_SCALE", "BlinkTake", "BlinkPosterior",
           "BlinkFit", "BlinkPPC", "fit_blink_posterior", "log_posterior", "sample_blink_onsets",
           "simulate_blink_counts", "blink_ppc", "blinks_to_arrays", "blinks_from_arrays"]

FAMILIES = ("truncnorm", "lognormal")
FIRST_MODES = ("stationary", "renewal")
MIN_INTERVAL = 0.2
#: (mean, sd) of the Normal priors on the two sampled parameters, per family.
PRIORS = {"truncnorm": ((math.log(3.0), 1.0), (0.0, 1.0)),
          "lognormal": ((math.log(3.0), 1.0), (math.log(0.5), 1.0))}
#: prior sd (log scale) of a style around its actor's pooled fit, ``pooling="actor"``
POOL_SCALE = 0.5
_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
_FORMAT = {"kind": "bayes_sfc.blinks", "version": 1}


# --------------------------------------------------------------------------- data

class BlinkTake(NamedTuple):
    """Blink onsets (s) of one take of ``duration`` s by ``actor`` in ``style``."""

    actor: str
    style: str
    duration: float
    onsets: np.ndarray
    id: str = ""


class _GroupData(NamedTuple):
    ibis: np.ndarray      # full intervals
    first: np.ndarray     # first onsets of takes with >= 1 blink
    tail: np.ndarray      # T - last onset of those takes
    empty: np.ndarray     # durations of takes without blinks
    ibis_st: tuple = (0, 0.0, 0.0, 0.0)    # _stats of ibis (of log ibis for lognormal)
    first_st: tuple = (0, 0.0, 0.0, 0.0)


def _stats(x: np.ndarray, log: bool) -> tuple[int, float, float, float]:
    """(n, mean, centred sum of squares, Σ log x) of ``x`` (of ``log x`` when ``log``): the
    Gaussian log-density sum needs only these."""
    x = np.asarray(x, float)
    if x.size == 0:
        return 0, 0.0, 0.0, 0.0
    lx = np.log(x)
    t = lx if log else x
    m = float(t.mean())
    return int(t.size), m, float(((t - m) ** 2).sum()), float(lx.sum())


def _group_data(takes: list[BlinkTake], family: str, first: str, min_interval: float) -> _GroupData:
    ibis, fst, tail, empty = [], [], [], []
    for tk in takes:
        on = np.sort(np.asarray(tk.onsets, float).ravel())
        T = float(tk.duration)
        if not T > 0:
            raise ValueError(f"take {tk.id or (tk.actor, tk.style)}: duration must be > 0, got {T}")
        if on.size and (on[0] < 0 or on[-1] > T):
            raise ValueError(f"take {tk.id or (tk.actor, tk.style)}: onsets outside [0, {T:.3f}] s")
        if on.size == 0:
            empty.append(T)
            continue
        iv = np.diff(on)
        if family == "truncnorm":
            low = iv[iv <= min_interval]
            if first == "renewal" and on[0] <= min_interval:
                raise ValueError(f"take {tk.id or (tk.actor, tk.style)}: first onset {on[0]:.3f} s is not above "
                                 f"min_interval = {min_interval} s, impossible with first='renewal' (the start "
                                 "counts as a blink); use first='stationary' for takes cut out of a longer recording")
            if low.size:
                raise ValueError(f"take {tk.id or (tk.actor, tk.style)}: interval {low.min():.3f} s is not above "
                                 f"min_interval = {min_interval} s (outside the truncated Gaussian's support); "
                                 "lower min_interval or merge close detections")
        ibis.extend(iv.tolist())
        fst.append(on[0])
        tail.append(T - on[-1])
    ibis, fst, tail, empty = (np.asarray(a, float) for a in (ibis, fst, tail, empty))
    log = family == "lognormal"
    return _GroupData(ibis, fst, tail, empty, _stats(ibis, log), _stats(fst, log))


# --------------------------------------------------------------------------- families
# Every function takes natural parameters ``loc``, ``scale`` broadcastable with ``x``.

def _log_phi(z):
    return -0.5 * z * z - _LOG_SQRT_2PI


def _log_g(z):
    """log(φ(z) − z Q(z)) = log ∫_z^∞ Q(v) dv, stable for all z."""
    z = np.asarray(z, float)
    out = np.empty_like(z)
    neg = z <= 0
    zn = z[neg]
    out[neg] = np.log(np.exp(_log_phi(zn)) - zn * np.exp(log_ndtr(-zn)))
    zp = z[~neg]
    mills = erfcx(zp / math.sqrt(2)) * math.sqrt(math.pi / 2)       # Q(z) / φ(z)
    r = 1.0 - zp * mills
    r = np.where(r > 0, r, 1.0 / np.maximum(zp, 1e-300) ** 2)       # asymptote 1/z² when rounding bites
    out[~neg] = _log_phi(zp) + np.log(r)
    return out


class _TruncNorm:
    name = "truncnorm"

    def __init__(self, a: float):
        self.a = float(a)

    def natural(self, th0, th1):
        return np.exp(th0), np.exp(th1)

    def log_z(self, mu, sig):
        return log_ndtr((mu - self.a) / sig)

    def logpdf(self, x, mu, sig):
        z = (x - mu) / sig
        lp = _log_phi(z) - np.log(sig) - self.log_z(mu, sig)
        return np.where(x > self.a, lp, -np.inf)

    def logsf(self, x, mu, sig, lz=None):
        z = (np.maximum(np.asarray(x, float), self.a) - mu) / sig
        return log_ndtr(-z) - (self.log_z(mu, sig) if lz is None else lz)

    def sum_logpdf(self, st, mu, sig, lz=None):
        """Σ logpdf over data summarised by :func:`_stats` (all data above ``a``)."""
        n, m, ss, _ = st
        return (-n * (np.log(sig) + _LOG_SQRT_2PI + (self.log_z(mu, sig) if lz is None else lz))
                - 0.5 * (ss + n * (m - mu) ** 2) / sig ** 2)

    def log_mean(self, mu, sig):
        alpha = (self.a - mu) / sig
        return np.log(mu + sig * np.exp(_log_phi(alpha) - self.log_z(mu, sig)))

    def log_int_sf(self, T, mu, sig):
        """log ∫_T^∞ S(u) du."""
        T, mu, sig = np.broadcast_arrays(np.asarray(T, float), mu, sig)
        z = (np.maximum(T, self.a) - mu) / sig
        above = np.log(sig) + _log_g(z) - self.log_z(mu, sig)
        return np.where(T >= self.a, above, np.logaddexp(np.log(np.maximum(self.a - T, 1e-300)), above))

    def sample(self, rng, mu, sig):
        mu, sig = np.broadcast_arrays(mu, sig)
        q = np.exp(self.log_z(mu, sig))                # P(X > a) of the untruncated normal
        u = rng.random(mu.shape)
        return np.maximum(mu - sig * ndtri(u * q), self.a)


class _LogNormal:
    name = "lognormal"

    def __init__(self, a: float = 0.0):
        self.a = 0.0

    def natural(self, th0, th1):
        return th0, np.exp(th1)

    def logpdf(self, x, m, s):
        x = np.asarray(x, float)
        lx = np.log(np.maximum(x, 1e-300))
        z = (lx - m) / s
        return np.where(x > 0, _log_phi(z) - np.log(s) - lx, -np.inf)

    def logsf(self, x, m, s, lz=None):
        x = np.asarray(x, float)
        z = (np.log(np.maximum(x, 1e-300)) - m) / s
        return np.where(x > 0, log_ndtr(-z), 0.0)

    def log_z(self, m, s):
        return 0.0

    def sum_logpdf(self, st, m, s, lz=None):
        n, lm, ss, slog = st
        return -slog - n * (np.log(s) + _LOG_SQRT_2PI) - 0.5 * (ss + n * (lm - m) ** 2) / s ** 2

    def log_mean(self, m, s):
        return m + 0.5 * s * s

    def log_int_sf(self, T, m, s):
        T, m, s = np.broadcast_arrays(np.asarray(T, float), m, s)
        lt = np.log(np.maximum(T, 1e-300))
        w = (lt - m) / s
        la = m + 0.5 * s * s + log_ndtr(s - w)
        lb = lt + log_ndtr(-w)
        ratio = np.exp(np.minimum(lb - la, 0.0))
        exact = la + np.log1p(-np.minimum(ratio, 1.0 - 1e-16))
        # far tail: mean residual life ≈ T s / w, so ∫ ≈ S(T) T s / w
        asym = lb + np.log(s / np.maximum(w, 1e-300))
        return np.where((1.0 - ratio > 1e-8) | (w <= 1.0), exact, asym)

    def sample(self, rng, m, s):
        m, s = np.broadcast_arrays(m, s)
        return np.exp(m + s * rng.standard_normal(m.shape))


def _family(name: str, min_interval: float):
    if name == "truncnorm":
        return _TruncNorm(min_interval)
    if name == "lognormal":
        return _LogNormal()
    raise ValueError(f"family must be one of {FAMILIES}, got {name!r}")


# --------------------------------------------------------------------------- posterior

def log_posterior(theta, data: _GroupData, fam, first: str, prior) -> np.ndarray:
    """Vectorised log posterior of one group: ``theta`` (W, 2) sampled parameters -> (W,).

    The sums of log densities of the fully observed intervals use sufficient
    statistics (count, mean, centred sum of squares), so a call costs a few
    array operations over the walkers plus one ``log_ndtr`` per censored term.
    """
    th = np.atleast_2d(np.asarray(theta, float))
    (m0, s0), (m1, s1) = prior
    lp = -0.5 * ((th[:, 0] - m0) / s0) ** 2 - 0.5 * ((th[:, 1] - m1) / s1) ** 2
    loc, scale = fam.natural(th[:, 0], th[:, 1])
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        lz = fam.log_z(loc, scale)
        lzc = lz if np.ndim(lz) == 0 else lz[:, None]
        lc, sc = loc[:, None], scale[:, None]
        if data.ibis.size:
            lp = lp + fam.sum_logpdf(data.ibis_st, loc, scale, lz)
        if data.tail.size:
            lp = lp + fam.logsf(data.tail[None, :], lc, sc, lzc).sum(axis=1)
        if first == "renewal":
            if data.first.size:
                lp = lp + fam.sum_logpdf(data.first_st, loc, scale, lz)
            if data.empty.size:
                lp = lp + fam.logsf(data.empty[None, :], lc, sc, lzc).sum(axis=1)
        else:
            lm = fam.log_mean(loc, scale)
            if data.first.size:
                lp = lp + fam.logsf(data.first[None, :], lc, sc, lzc).sum(axis=1) - data.first.size * lm
            if data.empty.size:
                lp = lp + fam.log_int_sf(data.empty[None, :], lc, sc).sum(axis=1) - data.empty.size * lm
    return np.where(np.isfinite(lp), lp, -np.inf)


class BlinkPosterior(NamedTuple):
    """Posterior draws of the IBI model (numpy only; save with :func:`blinks_to_arrays`).

    Attributes
    ----------
    loc, scale : (S, K) float
        Natural parameters per draw and group: ``truncnorm``: ``mu``, ``sigma``
        (seconds, of the Normal before truncation); ``lognormal``: ``m``, ``s``
        (of ``log IBI``).
    group_actor, group_style : (K,) str
    family : str
    first : str
        How the first interval was modelled (and is sampled by default).
    min_interval : float
        Truncation point of ``truncnorm`` (s).
    """

    loc: np.ndarray
    scale: np.ndarray
    group_actor: np.ndarray
    group_style: np.ndarray
    family: str
    first: str
    min_interval: float

    @property
    def keys(self) -> list[tuple[str, str]]:
        return [(str(a), str(s)) for a, s in zip(self.group_actor, self.group_style)]

    @property
    def n_draws(self) -> int:
        return int(self.loc.shape[0])

    def mean_interval(self) -> np.ndarray:
        """(S, K) mean inter-blink interval, seconds."""
        fam = _family(self.family, self.min_interval)
        with np.errstate(over="ignore"):
            return np.exp(fam.log_mean(self.loc, self.scale))

    def group_index(self, group) -> int:
        """Index of ``group`` -- an int or an ``(actor, style)`` pair."""
        if isinstance(group, (int, np.integer)):
            if not 0 <= int(group) < len(self.group_actor):
                raise IndexError(f"group {group} out of range (0..{len(self.group_actor) - 1})")
            return int(group)
        key = (str(group[0]), str(group[1]))
        for k, kk in enumerate(self.keys):
            if kk == key:
                return k
        known = ", ".join(f"{a}/{s}" for a, s in self.keys)
        raise UnknownStyleError(None, f"no blink model for actor {key[0]!r}, style {key[1]!r} (known: {known})")


class BlinkFit(NamedTuple):
    """Result of :func:`fit_blink_posterior`: the posterior and its diagnostics (per group)."""

    posterior: BlinkPosterior
    acceptance: np.ndarray       # (K,) mean acceptance fraction of the walkers
    autocorr: np.ndarray         # (K, 2) integrated autocorrelation time (steps) per sampled parameter
    n_effective: np.ndarray      # (K,) post-burn-in walker-steps / max autocorr time
    n_takes: np.ndarray          # (K,)
    n_blinks: np.ndarray         # (K,)
    warnings: tuple
    wall_s: float
    settings: dict


#: actor name of the style-level groups that predict a new speaker (``pooling="style"``)
NEW_SPEAKER = "*"


def _group_seed(seed: int, actor: str, style: str) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), zlib.crc32(actor.encode()), zlib.crc32(style.encode())])


def _run_group(gd, fam, first, prior, ss, *, nwalkers, nsteps, burn, n_draws):
    """One emcee run: (draws of theta (n, 2), acceptance, autocorr (2,), kept steps)."""
    def lp(th):
        return log_posterior(th, gd, fam, first, prior)

    def nlp(th):
        v = lp(th[None])[0]
        return -float(v) if np.isfinite(v) else 1e300

    x0 = np.array([prior[0][0], prior[1][0]])
    res = minimize(nlp, x0, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 2000})
    centre = res.x if np.isfinite(lp(res.x[None])[0]) else x0
    rng = np.random.default_rng(ss)
    p0 = centre[None, :] + 0.05 * rng.standard_normal((nwalkers, 2))
    bad = ~np.isfinite(lp(p0))
    while bad.any():
        p0[bad] = centre[None, :] + 0.01 * rng.standard_normal((int(bad.sum()), 2))
        bad = ~np.isfinite(lp(p0))
    sampler = emcee.EnsembleSampler(nwalkers, 2, lp, vectorize=True)
    sampler.random_state = np.random.RandomState(int(rng.integers(2 ** 31 - 1))).get_state()
    sampler.run_mcmc(p0, nsteps, progress=False)
    chain = sampler.get_chain(discard=burn)                   # (steps, walkers, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t_ac = np.asarray(sampler.get_autocorr_time(discard=burn, quiet=True, tol=0), float)
    flat = chain.reshape(-1, 2)
    idx = np.unique(np.linspace(0, flat.shape[0] - 1, min(int(n_draws), flat.shape[0])).round().astype(int))
    return flat[idx], float(np.mean(sampler.acceptance_fraction)), t_ac, chain.shape[0]


def fit_blink_posterior(takes, *, family: str = "truncnorm", first: str = "renewal",
                        min_interval: float = MIN_INTERVAL, pooling: str = "none", nwalkers: int = 32,
                        nsteps: int = 3000, burn: int = 500, n_draws: int = 2000, seed: int = 0,
                        prior=None) -> BlinkFit:
    """emcee posterior of the IBI distribution of every (actor, style) group in ``takes``.

    Parameters
    ----------
    takes : iterable of BlinkTake
    family : "truncnorm" or "lognormal"
    first : "renewal" (default) or "stationary" (module docstring, "Censoring")
    min_interval : float
        Truncation of ``truncnorm`` (s); an observed interval at or below it raises ValueError.
    pooling : "none" (default), "style" or "actor"
        ``"style"``: empirical-Bayes partial pooling across the actors of a
        style: all the style's takes (every actor) are fitted as one group, each
        (actor, style) prior is centred on that pooled posterior (sd as for
        ``"actor"``), and the result gains one group ``(NEW_SPEAKER, style)``
        per style: the pooled draws plus an actor deviation ``N(0, POOL_SCALE)``
        on each sampled parameter, the style-level prediction for a speaker
        the model never saw.
        ``"actor"``: empirical-Bayes partial pooling across the styles of an
        actor.  All the actor's takes are first fitted as one group (with the
        base prior); each style's prior is then centred on that pooled
        posterior's mean of the two sampled parameters, with sd
        ``sqrt(POOL_SCALE² + pooled posterior variance)`` (``POOL_SCALE`` = 0.5 on
        the log scale: styles differ by up to a factor ~2 in mean interval).  A
        style with few blinks is pulled towards the actor's rate instead of the
        generic prior.  The pooled fit's draws are not returned.
    nwalkers, nsteps, burn : emcee settings (walkers, steps per walker, discarded steps)
    n_draws : int
        Draws kept per group, evenly spaced over the post-burn-in walker-steps.
    seed : int
    prior : ((m0, s0), (m1, s1)), optional
        Normal priors of the two sampled parameters (default :data:`PRIORS`).

    Returns
    -------
    BlinkFit
        Groups sorted by (actor, style).  ``settings["priors"]`` holds the prior
        each group was fitted with.
    """
    fam, prior = _checked_options(family, first, pooling, min_interval, prior, burn=burn, nsteps=nsteps)
    groups, keys = _takes_by_group(takes)
    run = dict(nwalkers=int(nwalkers), nsteps=int(nsteps), burn=int(burn), n_draws=int(n_draws))
    t0 = time.perf_counter()
    fit = dict(family=family, first=first, fam=fam, seed=seed, run=run)
    group_prior, new_speaker = _pooled_priors(groups, keys, pooling, prior=prior, **fit)
    rows = [_fit_group(groups[k], k, group_prior[k], **fit) for k in keys]
    keys = keys + _add_new_speaker_groups(rows, group_prior, new_speaker, fam=fam, prior=prior)
    notes = [n for r in rows for n in r["notes"]]
    for n in notes:
        warnings.warn(n, RuntimeWarning, stacklevel=2)
    post = _stacked_posterior(rows, keys, family=family, first=first, fam=fam)
    settings = {"family": family, "first": first, "min_interval": float(fam.a), "pooling": pooling,
                **run, "n_draws": post.n_draws, "seed": int(seed),
                "priors": {f"{a}/{s}": [list(p) for p in group_prior[(a, s)]] for a, s in keys}}
    return _blink_fit(post, rows, notes, wall_s=time.perf_counter() - t0, settings=settings)


def _checked_options(family: str, first: str, pooling: str, min_interval: float, prior, *, burn: int, nsteps: int):
    """(interval family, prior) of :func:`fit_blink_posterior`'s options; ValueError on a bad option."""
    if first not in FIRST_MODES:
        raise ValueError(f"first must be one of {FIRST_MODES}, got {first!r}")
    if pooling not in ("none", "actor", "style"):
        raise ValueError(f"pooling must be 'none', 'style' or 'actor', got {pooling!r}")
    fam = _family(family, min_interval)
    prior = PRIORS[family] if prior is None else tuple(tuple(map(float, p)) for p in prior)
    if burn >= nsteps:
        raise ValueError(f"burn ({burn}) must be smaller than nsteps ({nsteps})")
    return fam, prior


def _takes_by_group(takes) -> tuple[dict[tuple[str, str], list[BlinkTake]], list[tuple[str, str]]]:
    """(the takes of every (actor, style) group, the groups sorted); ValueError when there is no take."""
    takes = [tk if isinstance(tk, BlinkTake) else BlinkTake(*tk) for tk in takes]
    if not takes:
        raise ValueError("no takes")
    groups: dict[tuple[str, str], list[BlinkTake]] = {}
    for tk in takes:
        groups.setdefault((str(tk.actor), str(tk.style)), []).append(tk)
    return groups, sorted(groups)


def _add_new_speaker_groups(rows: list, group_prior: dict, new_speaker: dict, *, fam, prior) -> list:
    """Append one row per style of ``new_speaker`` (:func:`_pooled_priors`) to ``rows`` and its prior to
    ``group_prior``; returns the new groups' keys ``(NEW_SPEAKER, style)``."""
    for style, (th, nt, nb) in sorted(new_speaker.items()):
        loc, scale = fam.natural(th[:, 0], th[:, 1])
        rows.append({"loc": loc, "scale": scale, "acc": float("nan"), "tau": np.full(2, np.nan),
                     "neff": float("nan"), "n_takes": nt, "n_blinks": nb, "notes": []})
        group_prior[(NEW_SPEAKER, style)] = prior
    return [(NEW_SPEAKER, st) for st in sorted(new_speaker)]


def _stacked_posterior(rows: list, keys: list, *, family: str, first: str, fam) -> BlinkPosterior:
    """The groups' draws (each cut to the fewest any group has) as one posterior, groups in ``keys``' order."""
    S = min(len(r["loc"]) for r in rows)
    return BlinkPosterior(loc=np.stack([r["loc"][:S] for r in rows], axis=1),
                          scale=np.stack([r["scale"][:S] for r in rows], axis=1),
                          group_actor=np.array([a for a, _ in keys], dtype=str),
                          group_style=np.array([s for _, s in keys], dtype=str), family=family, first=first,
                          min_interval=float(fam.a))


def _blink_fit(post: BlinkPosterior, rows: list, notes: list, *, wall_s: float, settings: dict) -> BlinkFit:
    """The :class:`BlinkFit` of ``post``, with each group's diagnostics and counts from its row."""
    col = {name: np.asarray([r[name] for r in rows]) for name in ("acc", "tau", "neff", "n_takes", "n_blinks")}
    return BlinkFit(posterior=post, acceptance=col["acc"], autocorr=col["tau"], n_effective=col["neff"],
                    n_takes=col["n_takes"], n_blinks=col["n_blinks"], warnings=tuple(notes), wall_s=wall_s,
                    settings=settings)


def _pooled_fit(pooled, seed_seq, *, family, first, fam, prior, run):
    """Fit ``pooled`` takes as one group with the base prior: (draws (n, 2), the prior it gives each member).

    The member prior is centred on the pooled posterior mean of each sampled
    parameter, with sd ``sqrt(POOL_SCALE² + pooled posterior variance)``.
    """
    gd = _group_data(pooled, family, first, fam.a)
    th, *_ = _run_group(gd, fam, first, prior, seed_seq, **run)
    mu, var = th.mean(axis=0), th.var(axis=0)
    return th, tuple((float(mu[i]), float(math.sqrt(POOL_SCALE ** 2 + var[i]))) for i in range(2))


def _pooled_priors(groups: dict, keys: list, pooling: str, *, family, first, fam, prior, seed, run):
    """(prior of each (actor, style) group, new-speaker draws per style) under ``pooling``.

    ``"none"``: the base prior everywhere and no new-speaker group.  ``"actor"`` /
    ``"style"``: each group's prior from the pooled fit of its actor / style
    (:func:`_pooled_fit`); ``"style"`` also gives, per style, the pooled draws plus an
    actor deviation ``N(0, POOL_SCALE)`` with the pooled takes' and blinks' counts.
    """
    fit = dict(family=family, first=first, fam=fam, prior=prior, run=run)
    group_prior = {k: prior for k in keys}
    new_speaker = {}
    if pooling == "actor":
        for actor in sorted({a for a, _ in keys}):
            pooled = [tk for (a, _), tks in groups.items() if a == actor for tk in tks]
            _, pp = _pooled_fit(pooled, _group_seed(seed, actor, "\x00pooled"), **fit)
            for k in keys:
                if k[0] == actor:
                    group_prior[k] = pp
    if pooling == "style":
        for style in sorted({st for _, st in keys}):
            pooled = [tk for (_, st), tks in groups.items() if st == style for tk in tks]
            th, pp = _pooled_fit(pooled, _group_seed(seed, "\x00pooled", style), **fit)
            for k in keys:
                if k[1] == style:
                    group_prior[k] = pp
            rng = np.random.default_rng(_group_seed(seed, NEW_SPEAKER, style))
            new_speaker[style] = (th + POOL_SCALE * rng.standard_normal(th.shape), len(pooled),
                                  int(sum(np.size(tk.onsets) for tk in pooled)))
    return group_prior, new_speaker


def _fit_group(takes: list, key: tuple[str, str], group_prior, *, family, first, fam, seed, run) -> dict:
    """The emcee fit of one (actor, style) group: natural-scale draws, diagnostics, counts and warnings."""
    actor, style = key
    gd = _group_data(takes, family, first, fam.a)
    th, a, t_ac, kept = _run_group(gd, fam, first, group_prior, _group_seed(seed, actor, style), **run)
    loc, scale = fam.natural(th[:, 0], th[:, 1])
    finite = np.all(np.isfinite(t_ac))
    return {"loc": loc, "scale": scale, "acc": a, "tau": t_ac,
            "neff": kept * run["nwalkers"] / float(np.max(t_ac)) if finite else float("nan"),
            "n_takes": len(takes), "n_blinks": int(sum(np.size(tk.onsets) for tk in takes)),
            "notes": _convergence_notes(f"{actor}/{style}", a, t_ac, kept)}


def _convergence_notes(name: str, acceptance: float, t_ac: np.ndarray, kept: int) -> list[str]:
    """Warnings on one emcee run: a chain shorter than 50 autocorrelation times, an odd acceptance fraction."""
    notes = []
    if not np.all(np.isfinite(t_ac)) or kept < 50 * float(np.max(t_ac)):
        notes.append(f"{name}: chain of {kept} steps after burn-in is shorter than 50 "
                     f"autocorrelation times (tau = {np.round(t_ac, 1).tolist()}); increase nsteps")
    if not 0.1 <= acceptance <= 0.9:
        notes.append(f"{name}: acceptance fraction {acceptance:.2f} outside [0.1, 0.9]")
    return notes


# --------------------------------------------------------------------------- simulation

def _first_interval(fam, rng, loc, scale, first: str) -> np.ndarray:
    if first == "renewal":
        return fam.sample(rng, loc, scale)
    # stationary: invert G(t) = 1 − I(t) / E[X] by bisection (log space)
    loc, scale = np.broadcast_arrays(np.asarray(loc, float), np.asarray(scale, float))
    lm = fam.log_mean(loc, scale)
    target = np.log1p(-rng.random(loc.shape))                 # log(1 − u)

    def below(t):                                             # G(t) >= u  <=>  log I(t) − log m <= log(1 − u)
        return fam.log_int_sf(t, loc, scale) - lm <= target

    lo = np.zeros(loc.shape)
    hi = np.exp(lm) * 4.0 + fam.a + 1.0
    for _ in range(200):
        ok = below(hi)
        if ok.all():
            break
        hi = np.where(ok, hi, hi * 2.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        ok = below(mid)
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid)
    return 0.5 * (lo + hi)


def _rng(seed=None, key=None) -> np.random.Generator:
    if (seed is None) == (key is None):
        raise ValueError("pass exactly one of seed= (int or numpy Generator) and key= (a JAX PRNG key)")
    if key is not None:
        return numpy_rng(key)       # default_rng of the key's words
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def sample_blink_onsets(post: BlinkPosterior, *, duration: float, group, seed=None, key=None, draw: int | None = None,
                        first: str | None = None) -> np.ndarray:
    """Blink onsets (s) for a sentence of ``duration`` s, from one posterior draw.

    The first interval is drawn from the start of the sentence (``first``:
    ``"renewal"`` = one interval, as in the article; ``"stationary"`` = the
    forward-recurrence time; default: the posterior's ``first``), then interval
    after interval until ``duration`` is passed.  ``draw`` picks the posterior
    draw (default: drawn with the same generator).  Same seed (or key) → same bytes.
    """
    rng = _rng(seed, key)
    k = post.group_index(group)
    fam = _family(post.family, post.min_interval)
    first = post.first if first is None else first
    if first not in FIRST_MODES:
        raise ValueError(f"first must be one of {FIRST_MODES}, got {first!r}")
    d = int(rng.integers(post.n_draws)) if draw is None else int(draw)
    if not 0 <= d < post.n_draws:
        raise IndexError(f"draw {d} out of range (0..{post.n_draws - 1})")
    loc, scale = np.asarray(post.loc[d, k], float), np.asarray(post.scale[d, k], float)
    t = float(_first_interval(fam, rng, loc[None], scale[None], first)[0])
    out = []
    while t < float(duration):
        out.append(t)
        t += float(fam.sample(rng, loc[None], scale[None])[0])
    return np.asarray(out, float)


def simulate_blink_counts(family: str, loc, scale, durations, rng, *, first: str = "renewal",
                          min_interval: float = MIN_INTERVAL) -> np.ndarray:
    """Blink counts of renewal processes: one per element of the broadcast ``loc``, ``scale``, ``durations``."""
    fam = _family(family, min_interval)
    loc, scale, T = np.broadcast_arrays(np.asarray(loc, float), np.asarray(scale, float),
                                        np.asarray(durations, float))
    t = _first_interval(fam, rng, loc, scale, first)
    count = np.zeros(loc.shape, dtype=np.int64)
    alive = t < T
    while alive.any():
        count += alive
        step = np.zeros(loc.shape)
        step[alive] = fam.sample(rng, loc[alive], scale[alive])
        t = t + step
        alive &= t < T
    return count


class BlinkPPC(NamedTuple):
    """Posterior predictive check of blink counts per take.

    ``quantile[i]`` is the mid-quantile ``P(rep < obs) + P(rep = obs) / 2`` of the
    observed count in take i's predictive distribution (≈ uniform when the model
    fits).  ``p_value``: posterior predictive p-value of the discrepancy
    ``Σ_i (n_i − E_i)² / V_i`` (E, V: predictive mean and variance per take),
    ``P(D(rep) ≥ D(obs))``; ``p_total``: two-sided p-value of the total count.
    """

    take_ids: tuple
    groups: tuple
    observed: np.ndarray        # (N,)
    simulated: np.ndarray       # (n_sims, N)
    predictive_mean: np.ndarray
    quantile: np.ndarray        # (N,)
    p_value: float
    p_total: float


def blink_ppc(post: BlinkPosterior, takes, *, seed: int = 0, n_sims: int = 1000) -> BlinkPPC:
    """Simulate blink counts for every take (its group, its duration) from posterior draws and compare.

    Draw ``j`` of the simulation uses the same posterior draw for every take
    (draws spread evenly over the posterior).  See :class:`BlinkPPC`.
    """
    takes = [tk if isinstance(tk, BlinkTake) else BlinkTake(*tk) for tk in takes]
    if not takes:
        raise ValueError("no takes")
    rng = np.random.default_rng(seed)
    n_sims = int(n_sims)
    d = np.linspace(0, post.n_draws - 1, n_sims).round().astype(int)
    k = np.array([post.group_index((tk.actor, tk.style)) for tk in takes])
    T = np.array([float(tk.duration) for tk in takes])
    obs = np.array([np.size(tk.onsets) for tk in takes], dtype=np.int64)
    sim = simulate_blink_counts(post.family, post.loc[d][:, k], post.scale[d][:, k], T[None, :], rng,
                                first=post.first, min_interval=post.min_interval)
    E = sim.mean(axis=0)
    V = sim.var(axis=0)
    quant = (sim < obs[None]).mean(axis=0) + 0.5 * (sim == obs[None]).mean(axis=0)

    def disc(n):
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(V > 0, (n - E) ** 2 / np.where(V > 0, V, 1.0), np.where(n == E, 0.0, np.inf))
        return r.sum(axis=-1)

    d_obs = disc(obs)
    d_rep = disc(sim)
    p = float(np.mean(d_rep >= d_obs))
    tot_obs, tot_rep = obs.sum(), sim.sum(axis=1)
    p_tot = float(min(1.0, 2 * min(np.mean(tot_rep <= tot_obs), np.mean(tot_rep >= tot_obs))))
    return BlinkPPC(take_ids=tuple(tk.id for tk in takes), groups=tuple((tk.actor, tk.style) for tk in takes),
                    observed=obs, simulated=sim, predictive_mean=E, quantile=quant, p_value=p, p_total=p_tot)


# --------------------------------------------------------------------------- store

def blinks_to_arrays(post: BlinkPosterior, prefix: str = "blinks") -> dict[str, np.ndarray]:
    """Plain numpy arrays (float, str; no objects) for an ``npz`` file."""
    return pack(prefix, {"loc": np.asarray(post.loc, float), "scale": np.asarray(post.scale, float),
                         "group_actor": np.asarray(post.group_actor, dtype=str),
                         "group_style": np.asarray(post.group_style, dtype=str)},
                meta={**_FORMAT, "family": post.family, "first": post.first, "min_interval": float(post.min_interval)})


def blinks_from_arrays(d, prefix: str = "blinks") -> BlinkPosterior:
    """Inverse of :func:`blinks_to_arrays` (``d``: a dict or an open ``np.load`` file).

    Raises ``KeyError`` or ``ValueError`` as :func:`bayes_sfc.records.unpack` does, and ``ValueError`` for
    an unknown family, or arrays that do not fit together.
    """
    a, meta = unpack(d, prefix, ("loc", "scale", "group_actor", "group_style"), what="blink posterior",
                     kind=_FORMAT["kind"], version=_FORMAT["version"])
    if meta.get("family") not in FAMILIES or meta.get("first") not in FIRST_MODES:
        raise ValueError(f"unknown family or first-interval mode in {meta!r}")
    loc, scale = a["loc"].astype(float), a["scale"].astype(float)
    ga, gs = a["group_actor"].astype(str), a["group_style"].astype(str)
    if loc.ndim != 2 or scale.shape != loc.shape or ga.shape != (loc.shape[1],) or gs.shape != ga.shape:
        raise ValueError(f"blink arrays do not fit together: loc {loc.shape}, scale {scale.shape}, "
                         f"groups {ga.shape}/{gs.shape}")
    return BlinkPosterior(loc=loc, scale=scale, group_actor=ga, group_style=gs, family=meta["family"],
                          first=meta["first"], min_interval=float(meta["min_interval"]))
