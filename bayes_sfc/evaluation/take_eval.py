"""Held-out comparison of the take model with the simple anchors, the article's baseline and the previous model.

Every predictor is scored on the *same* held-out values: the expressive takes of
the held-out sentences that have a neutral take of the same actor and sentence
(the input a conversion starts from), f0 on measured points only, C on its own
scale, energy in dB.  Predictors (all fitted on the training sentences only):

``constant``        the training mean per (actor, style, output)
``neutral_shift``   the neutral take + the training mean of (expressive − neutral)
                    per (actor, style, output) (f0 where the neutral is unvoiced:
                    its utterance mean + the shift)
``baseline``        the article's deterministic MLP (weight decay 1e-4)
``baseline_wd1e-2`` the same, regularised (weight decay 1e-2)
``previous``        the ramps-only Bayesian generators (posterior mean; ``--inputs ramps``)
``take``            the take model (posterior mean)

For the two Bayesian models also: CRPS of the syllable values, the energy
score of each take's vector of values (lower is better for both), 50 % / 90 %
interval coverage of syllable values and of utterance means.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ..errors import UnknownStyleError
from ..features.featureset import FeatureSet
from ..inference.fit import fit_generators
from ..inference.take_fit import TAKE_STEPS, fit_take, shared_shape
from ..models.baseline import baseline_predict, fit_baseline
from ..models.data import build_data
from ..models.posterior import predict_mean_std
from ..models.take import TakeConfig
from ..models.take_data import build_take_data, from_model_scale, neutral_reference, paired_input
from ..models.take_posterior import predict_take
from ..seeds import numpy_seed, subkeys
from .metrics import cluster_bootstrap_interval, crps_samples, rmse
from .variants_eval import real_spread

logger = logging.getLogger(__name__)

__all__ = ["anchor_predictions", "energy_score", "take_fold", "score_fold_rows", "GROUP_COLUMNS"]

#: feature group -> columns of the (n, 5) raw layout (f0 ×3, C, energy)
GROUP_COLUMNS = {"melody": slice(0, 3), "rhythm": slice(3, 4), "energy": slice(4, 5)}
#: variants drawn per held-out line for the diversity check (`convert --samples 5`)
N_VARIANTS = 5


def _raw(fs: FeatureSet, k: int) -> np.ndarray:
    sl = fs.utterance_slice(k)
    f0 = np.where(fs.arrays["f0_mask"][sl], fs.arrays["f0"][sl], np.nan)
    return np.column_stack([f0, fs.arrays["C"][sl], fs.arrays["energy"][sl]])


def energy_score(draws: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float:
    """Energy score of draws (S, m) of one vector against its truth (m,), observed entries only."""
    x = draws[:, mask]
    y = truth[mask]
    if x.shape[1] == 0:
        return float("nan")
    d1 = np.mean(np.linalg.norm(x - y[None], axis=1))
    half = x.shape[0] // 2
    d2 = np.mean(np.linalg.norm(x[:half] - x[half:2 * half], axis=1))
    return float(d1 - 0.5 * d2)


def anchor_predictions(fs: FeatureSet, train: list[int], test: list[int], *, by_actor: bool = True) -> dict:
    """``constant`` and ``neutral_shift`` predictions (n, 5) raw for each test take with a neutral input.

    Groups are (actor, style), or the style alone with ``by_actor=False`` (a new speaker).
    """
    ref = neutral_reference(fs)
    cons, shift = {}, {}

    def grp(u):
        return (u["actor"], u["style"]) if by_actor else u["style"]

    for k in train:
        u = fs.utterances[k]
        if u["style"] == fs.neutral_style:
            continue
        y = _raw(fs, k)
        cons.setdefault(grp(u), []).append(y)
        pi = paired_input(fs, k, ref)
        if pi is not None:
            x = from_model_scale(pi[0].x)
            xbar = np.nanmean(x[:, :3]) if np.isfinite(x[:, :3]).any() else 0.0
            x[:, :3] = np.where(np.isfinite(x[:, :3]), x[:, :3], xbar)
            shift.setdefault(grp(u), []).append(y - x)
    c_mean = {g: np.nanmean(np.concatenate(v), axis=0) for g, v in cons.items()}
    s_mean = {g: np.nanmean(np.concatenate(v), axis=0) for g, v in shift.items()}
    out = {"constant": {}, "neutral_shift": {}}
    for k in test:
        u = fs.utterances[k]
        g = grp(u)
        pi = paired_input(fs, k, ref)
        if u["style"] == fs.neutral_style or pi is None:
            continue
        n = u["n_syllables"]
        out["constant"][k] = np.broadcast_to(c_mean.get(g, np.full(5, np.nan)), (n, 5)).copy()
        x = from_model_scale(pi[0].x)
        xbar = np.nanmean(x[:, :3]) if np.isfinite(x[:, :3]).any() else 0.0
        x[:, :3] = np.where(np.isfinite(x[:, :3]), x[:, :3], xbar)
        out["neutral_shift"][k] = x + s_mean.get(g, np.full(5, np.nan))[None]
    return out


def point_prediction(mean_draws: np.ndarray, take_draws: np.ndarray) -> np.ndarray:
    """The posterior-mean take (n, 5), raw units with C, from mean-contour and predictive-take draws.

    Linear outputs: the average of the contour means.  Rhythm is modelled as
    ``log(1 + C)``, so its point prediction is the mean of C of a log-normal with
    the predictive takes' log-scale mean ``μ`` and variance ``σ²``:
    ``exp(μ + σ²/2) − 1``, not ``exp(μ) − 1``.  For a Gaussian residual that is
    what the average of ``expm1`` over the takes estimates; under a Student-t
    residual (``TakeConfig.student``) the mean of C does not exist
    (``E exp(t) = ∞``), and that average is ruled by its largest draw (EmoDB
    leave-sentences-out with a Student-t rhythm: RMSE 1.81, 3.4× the Gaussian
    model's 0.53), while ``μ`` and ``σ²`` stay finite for ν > 2.
    """
    out = from_model_scale(mean_draws).mean(0)
    lz = np.asarray(take_draws, float)[:, :, 3]
    out[:, 3] = np.expm1(lz.mean(0) + 0.5 * lz.var(0))
    return out


def take_fold(fs: FeatureSet, post, test: list[int], *, key, num_draws: int = 200, new_actor: bool = False) -> dict:
    """Take-model posterior mean, predictive take draws and variants (raw, C scale) for each test take with an input.

    Test take ``i`` (position in ``test``) has its own key ``fold_in(key, i)``, split into ``mean``
    (the posterior mean's draws), ``takes`` (the predictive takes: independent draws of the marginal
    predictive, for scores and intervals) and ``line`` (the line key of its ``N_VARIANTS`` variants:
    repeated takes of that one line, as :func:`~bayes_sfc.synthesis.variants.sample_variants` draws them,
    for the diversity check).
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    ref = neutral_reference(fs)
    mean, draws, variants = {}, {}, {}
    for i, k in enumerate(test):
        u = fs.utterances[k]
        pi = paired_input(fs, k, ref)
        if u["style"] == fs.neutral_style or pi is None or u["style"] not in post.styles:
            continue
        actor = None if new_actor else u["actor"]
        kk = subkeys(jax.random.fold_in(key, i), ("mean", "takes", "line"))
        m = predict_take(post, pi[0], actor=actor, style=u["style"], key=kk["mean"], kind="mean",
                         num_draws=num_draws)
        d = predict_take(post, pi[0], actor=actor, style=u["style"], key=kk["takes"], kind="take",
                         num_draws=num_draws)
        mean[k] = point_prediction(m, d)
        draws[k] = from_model_scale(d)
        variants[k] = from_model_scale(predict_take(post, pi[0], actor=actor, style=u["style"], key=kk["line"],
                                                    kind="take", num_draws=N_VARIANTS, line_key=kk["line"]))
    return {"mean": mean, "draws": draws, "variants": variants}


def score_fold_rows(fs: FeatureSet, preds: dict, draws: dict, keys: list[int], *, seed: int = 0) -> dict:
    """Pooled scores over ``keys`` (test takes every predictor covers): RMSE per predictor and group,
    and for each set of draws CRPS, energy score and coverage (syllables, utterance means; the utterance
    coverage with a 95 % bootstrap interval that resamples lines, an actor's sentence, seeded by ``seed``)."""
    truth = {k: _raw(fs, k) for k in keys}
    out = {}
    for gname, cols in GROUP_COLUMNS.items():
        t = np.concatenate([truth[k][:, cols] for k in keys])
        ok = np.isfinite(t)
        r = {"n_values": int(ok.sum())}
        for pname, p in preds.items():
            v = np.concatenate([p[k][:, cols] for k in keys])
            r[f"rmse_{pname}"] = rmse(v, t, ok & np.isfinite(v))
        for dname, dd in draws.items():
            D = np.concatenate([dd[k][:, :, cols] for k in keys], axis=1)
            r[f"crps_{dname}"] = crps_samples(D, t, ok)
            es = [energy_score(dd[k][:, :, cols].reshape(dd[k].shape[0], -1), truth[k][:, cols].ravel(),
                               np.isfinite(truth[k][:, cols].ravel())) for k in keys]
            r[f"energy_score_{dname}"] = float(np.nanmean(es))
            for prob in (0.5, 0.9):
                lo, hi = np.quantile(D, [(1 - prob) / 2, (1 + prob) / 2], axis=0)
                r[f"coverage{int(prob * 100)}_{dname}"] = float(((t >= lo) & (t <= hi))[ok].mean())
                cov_u, lines = [], []
                for k in keys:
                    tk = truth[k][:, cols]
                    okk = np.isfinite(tk)
                    if not okk.any():
                        continue
                    um = np.array([x[okk].mean() for x in dd[k][:, :, cols]])
                    a, b = np.quantile(um, [(1 - prob) / 2, (1 + prob) / 2])
                    cov_u.append(a <= tk[okk].mean() <= b)
                    lines.append(f"{fs.utterances[k]['actor']}/{fs.utterances[k]['sentence']}")
                r[f"utt_coverage{int(prob * 100)}_{dname}"] = float(np.mean(cov_u))
                r[f"utt_coverage{int(prob * 100)}_{dname}_interval"] = cluster_bootstrap_interval(
                    cov_u, lines, seed=seed)
        out[gname] = r
    return out


def _ramps_predictions(fs: FeatureSet, post, baselines: dict, test: list[int], *, key, num_draws: int) -> dict:
    """Posterior-mean and draws of the ramps-only generators, and the baselines' contours, as (n, 5) raw."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    names = {s.name: g for g, s in enumerate(post.groups)}
    out = {"previous": {}, "previous_draws": {}, **{b: {} for b in baselines}}

    def as5(a):          # (..., n, G, D) -> (..., n, 5)
        return np.concatenate([a[..., names["melody"], :3], a[..., names["rhythm"], :1],
                               a[..., names["energy"], :1]], axis=-1)

    for i, k in enumerate(test):
        u = fs.utterances[k]
        if u["style"] == fs.neutral_style:
            continue
        kk = subkeys(jax.random.fold_in(key, i), ("generators", "noise"))     # test take i: its own keys
        mu, sig = predict_mean_std(post, u["n_syllables"], u["actor"], u["style"], key=kk["generators"],
                                   num_draws=num_draws)
        noise = np.asarray(jax.random.normal(kk["noise"], mu.shape))
        out["previous"][k] = as5(mu).mean(0)
        out["previous_draws"][k] = as5(mu + sig[:, None] * noise)
        for b, base in baselines.items():
            try:
                out[b][k] = as5(baseline_predict(base, u["n_syllables"], u["actor"], u["style"]))
            except UnknownStyleError:
                out[b][k] = np.full((u["n_syllables"], 5), np.nan)
    return out


def sentence_splits(fs: FeatureSet, folds: list[list[str]]) -> list[tuple[list[int], list[int]]]:
    """(training, test) utterance lists of leave-sentences-out folds."""
    return [([k for k, u in enumerate(fs.utterances) if u["sentence"] not in held],
             [k for k, u in enumerate(fs.utterances) if u["sentence"] in held]) for held in folds]


def actor_splits(fs: FeatureSet) -> list[tuple[list[int], list[int]]]:
    """(training, test) utterance lists of leave-one-actor-out folds (the new-speaker path)."""
    return [([k for k, u in enumerate(fs.utterances) if u["actor"] != a],
             [k for k, u in enumerate(fs.utterances) if u["actor"] == a]) for a in fs.actors]


def compare_on_folds(fs: FeatureSet, folds, *, seed: int = 0, steps: int = 1500,
                     take_steps: int | None = None, num_draws: int = 200, baseline_steps: int = 1500,
                     config=None, new_actor: bool = False, ramps_models: bool = True, keep_posteriors: bool = False,
                     progress: bool = False) -> dict:
    """Comparison of every predictor (module docstring) on the same held-out values.

    ``folds`` is a list of held-out sentence lists (leave-sentences-out) or of
    ``(train, test)`` utterance lists (e.g. :func:`actor_splits`; with
    ``new_actor=True`` the test actor is predicted as a new speaker, and the
    anchors are per style).  Returns the pooled scores (:func:`score_fold_rows`),
    posterior predictive checks, the number of takes scored and timings.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    preds, draws, variants = {}, {}, {}     # predictor / draw set / variant set -> take -> values
    keys: list[int] = []
    timing = {"take_fit_s": [], "previous_fit_s": [], "baseline_fit_s": []}
    fold_keys, posts = [], []
    splits = folds if folds and isinstance(folds[0], tuple) else sentence_splits(fs, folds)
    tds = [build_take_data(fs, utterances=train) for train, _ in splits]
    shape = shared_shape(tds)                     # every fold padded to one shape: one compiled program
    for f, (train, test) in enumerate(splits):
        # fold f: its own key, split into the take fit, the ramps-only fit, the baselines' fits and the
        # predictions of the take model and of the ramps-only models
        kf = subkeys(jax.random.fold_in(jax.random.PRNGKey(seed), f),
                     ("take", "previous", "baseline", "take_predictions", "ramps_predictions"))
        t0 = time.perf_counter()
        post, _ = fit_take(tds[f], key=kf["take"], config=config or TakeConfig(),
                           steps=take_steps or TAKE_STEPS, num_draws=num_draws, progress=progress, pad_to=shape)
        timing["take_fit_s"].append(time.perf_counter() - t0)
        if keep_posteriors:
            posts.append((post, test))
        if progress:
            logger.info("fold %d/%d: take model fitted in %.0f s", f + 1, len(splits), timing["take_fit_s"][-1])
        rp = (_ramps_fold(fs, train, test, keys=kf, steps=steps, num_draws=num_draws, baseline_steps=baseline_steps,
                          timing=timing) if ramps_models else {})
        an = anchor_predictions(fs, train, test, by_actor=not new_actor)
        tk = take_fold(fs, post, test, key=kf["take_predictions"], num_draws=num_draws, new_actor=new_actor)
        fold_keys.append(([k for k in tk["mean"] if k in an["constant"]], train))
        for k in tk["mean"]:
            if k not in an["constant"]:
                continue
            keys.append(k)
            for name, p in (("constant", an["constant"]), ("neutral_shift", an["neutral_shift"]),
                            *((n, rp[n]) for n in ("baseline", "baseline_wd1e-2", "previous") if n in rp),
                            ("take", tk["mean"])):
                preds.setdefault(name, {})[k] = p[k]
            draws.setdefault("take", {})[k] = tk["draws"][k]
            variants.setdefault("take", {})[k] = tk["variants"][k]
            if "previous_draws" in rp:
                draws.setdefault("previous", {})[k] = rp["previous_draws"][k]
    ppc = {name: pool_checks([(len(fk), posterior_predictive_checks(fs, draws[name], fk, tr,
                                                                    variants=variants.get(name)))
                              for fk, tr in fold_keys if fk]) for name in draws}
    boot = numpy_seed(subkeys(seed, ("bootstrap",))["bootstrap"])          # the coverage intervals' resampling
    return {"scores": score_fold_rows(fs, preds, draws, keys, seed=boot), "ppc": ppc, "n_takes": len(keys),
            **({"posteriors": posts} if keep_posteriors else {}),
            "folds": [sorted({fs.utterances[k]["sentence"] for k in te}) for _, te in splits], "timing": timing}


def _ramps_fold(fs: FeatureSet, train, test, *, keys: dict, steps: int, num_draws: int, baseline_steps: int,
                timing: dict) -> dict:
    """One fold's predictions by the ramps-only predictors: the previous Bayesian model and the article's
    baseline at both regularisations (their fit times appended to ``timing``)."""
    data = build_data(fs, utterances=train, groups=("melody", "rhythm", "energy"), actors=fs.actors,
                      styles=fs.styles)
    t0 = time.perf_counter()
    prev, _ = fit_generators(data, key=keys["previous"], steps=steps, num_draws=num_draws)
    timing["previous_fit_s"].append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    bases = {"baseline": fit_baseline(data, key=keys["baseline"], steps=baseline_steps)}
    timing["baseline_fit_s"].append(time.perf_counter() - t0)
    bases["baseline_wd1e-2"] = fit_baseline(data, key=keys["baseline"], steps=baseline_steps, weight_decay=1e-2)
    return _ramps_predictions(fs, prev, bases, test, key=keys["ramps_predictions"], num_draws=num_draws)

def pool_checks(parts: list[tuple[int, dict]]) -> dict:
    """Weighted mean (by held-out takes) of the numbers of several folds' :func:`posterior_predictive_checks`."""
    if not parts:
        return {}

    def pool(xs):
        if isinstance(xs[0][1], dict):
            return {k: pool([(w, d[k]) for w, d in xs]) for k in xs[0][1]}
        v = np.array([x for _, x in xs], float)
        w = np.array([w for w, _ in xs], float)
        ok = np.isfinite(v)
        return float(np.sum(v[ok] * w[ok]) / np.sum(w[ok])) if ok.any() else float("nan")

    return pool(parts)


def utterance_stats(v: np.ndarray, expected: np.ndarray) -> dict:
    """Utterance-level statistics of one take's (n, 5) raw values (f0 ×3 st, C, energy dB).

    ``expected`` is the take's Δ' per syllable (s): the duration is Σ Δ'(1 + C).  ``f0_slope`` is the
    least-squares slope of the nuclei's mean f0 over relative position (st per utterance), the
    statistic of :mod:`bayes_sfc.evaluation.listener`.
    """
    f0 = v[:, :3]
    ok = np.isfinite(f0)
    cnt = ok.sum(1)
    nuc = np.where(cnt > 0, np.where(ok, f0, 0.0).sum(1) / np.maximum(cnt, 1), np.nan)     # nucleus mean f0
    mid = f0[:, 1]
    both = np.isfinite(mid[1:]) & np.isfinite(mid[:-1])
    jumps = np.diff(mid)[both]
    dur = float(np.sum(expected * (1.0 + v[:, 3])))
    fin = np.isfinite(nuc)
    rel = (np.arange(nuc.size) + 0.5) / max(nuc.size, 1)          # relative position, the listener's ramp
    return {"f0_mean": float(np.mean(f0[ok])) if ok.any() else np.nan,
            "f0_sd": float(np.std(nuc[fin])) if fin.sum() > 1 else np.nan,
            "f0_slope": float(np.polyfit(rel[fin], nuc[fin], 1)[0]) if fin.sum() > 1 else np.nan,
            "energy_mean": float(np.mean(v[:, 4])), "energy_sd": float(np.std(v[:, 4])),
            "f0_jump_rms": float(np.sqrt(np.mean(jumps ** 2))) if jumps.size else np.nan,
            "duration_s": dur, "rate_syl_per_s": float(v.shape[0] / dur) if dur > 0 else np.nan}


def _pairwise_rms(draws: np.ndarray) -> float:
    """Mean RMS difference between pairs of draws (S, m) over their finite entries."""
    S = draws.shape[0]
    d = []
    for i in range(S):
        for j in range(i + 1, S):
            x = draws[i] - draws[j]
            x = x[np.isfinite(x)]
            if x.size:
                d.append(np.sqrt(np.mean(x ** 2)))
    return float(np.mean(d)) if d else float("nan")


def _finite_mean(values) -> float:
    """Mean of the finite values; NaN (without numpy's empty-slice warning) when there are none.

    A statistic can be undefined for a take (``f0_jump_rms`` without two adjacent voiced nuclei).
    """
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(np.mean(v)) if v.size else float("nan")


#: utterance statistics of the tail check (:func:`tail_checks`): mean f0 (st), mean energy (dB) and the log of
#: the duration over its neutral-based expectation (a tempo, comparable across sentences of different length)
TAIL_STATS = ("f0_mean", "energy_mean", "log_tempo")


def _tail_values(st: dict, expected: np.ndarray) -> dict:
    dur = st["duration_s"]
    tot = float(np.sum(expected))
    return {"f0_mean": st["f0_mean"], "energy_mean": st["energy_mean"],
            "log_tempo": float(np.log(dur / tot)) if dur > 0 and tot > 0 else np.nan}


def real_take_range(fs: FeatureSet, utterances) -> dict:
    """Largest real deviation of each :data:`TAIL_STATS` statistic from its (actor, style) mean.

    Over the expressive takes of ``utterances`` (the training takes) in cells of two takes or more: how far a
    real take's utterance mean f0, mean energy and log tempo stray from the other takes of its actor and style
    (different sentences, so sentence and take effects both count).
    """
    cells: dict = {}
    for k in utterances:
        u = fs.utterances[k]
        if u["style"] == fs.neutral_style:
            continue
        exp = np.asarray(fs.arrays["expected"][fs.utterance_slice(k)], float)
        cells.setdefault((u["actor"], u["style"]), []).append(_tail_values(utterance_stats(_raw(fs, k), exp), exp))
    out = {}
    for s in TAIL_STATS:
        devs = [np.abs(v - np.nanmean(v)) for v in (np.array([x[s] for x in c], float) for c in cells.values())
                if np.isfinite(v).sum() > 1]
        devs = np.concatenate(devs) if devs else np.array([])
        out[s] = float(np.nanmax(devs)) if np.isfinite(devs).any() else float("nan")
    return out


def tail_checks(real: list[dict], sims: list[list[dict]], limits: dict) -> dict:
    """How often the model's predictive takes stray further than any real take does (the tails of the predictive).

    ``real[i]`` and ``sims[i]`` are :func:`_tail_values` of held-out take ``i`` and of its predictive draws;
    ``limits`` the real range (:func:`real_take_range` of the training takes).  Deviations are taken from the
    median of the take's predictive draws.  Per statistic: ``limit``; ``model_beyond`` the share of predictive
    draws beyond it and ``real_beyond`` the share of held-out real takes beyond it; ``model_q95`` and
    ``real_q95`` the 95th percentiles of those absolute deviations, and their ratio.  A model whose predictive
    takes are no wider than the real ones has ``model_beyond`` near ``real_beyond`` and a ratio near 1.
    """
    out = {}
    for s in TAIL_STATS:
        md, rd = [], []
        for t, sm in zip(real, sims):
            v = np.array([x[s] for x in sm], float)
            v = v[np.isfinite(v)]
            if not v.size or not np.isfinite(t[s]):
                continue
            med = np.median(v)
            md.append(np.abs(v - med))
            rd.append(abs(t[s] - med))
        lim = limits.get(s, float("nan"))
        if not md:
            out[s] = {"limit": lim, **dict.fromkeys(("model_beyond", "real_beyond", "model_q95", "real_q95",
                                                      "q95_ratio"), float("nan"))}
            continue
        md, rd = np.concatenate(md), np.array(rd)
        mq, rq = float(np.quantile(md, 0.95)), float(np.quantile(rd, 0.95))
        out[s] = {"limit": lim,
                  "model_beyond": float(np.mean(md > lim)) if np.isfinite(lim) else float("nan"),
                  "real_beyond": float(np.mean(rd > lim)) if np.isfinite(lim) else float("nan"),
                  "model_q95": mq, "real_q95": rq, "q95_ratio": mq / rq if rq > 0 else float("nan")}
    return out


def _take_checks(t: dict, sims: list[dict]) -> tuple[dict, dict]:
    """One held-out take's checks: per statistic of ``t`` (its real :func:`utterance_stats`), whether the real
    value lies in the 90 % interval of ``sims`` (its predictive draws' statistics), and the predictive's mean,
    sd (``<stat>/sd``) and the real value's squared distance from the predictive median (``<stat>/err2``)."""
    row, mrow = {}, {}
    for s in t:
        vals = np.array([x[s] for x in sims], float)
        vals = vals[np.isfinite(vals)]
        real = vals.size > 0 and np.isfinite(t[s])
        mrow[s] = _finite_mean(vals)
        mrow[f"{s}/sd"] = float(np.std(vals)) if vals.size > 1 else np.nan
        mrow[f"{s}/err2"] = float((t[s] - np.median(vals)) ** 2) if real else np.nan
        row[s] = (np.quantile(vals, 0.05) <= t[s] <= np.quantile(vals, 0.95)) if real else np.nan
    return row, mrow


def posterior_predictive_checks(fs: FeatureSet, draws: dict, keys: list[int], train: list[int] | None = None,
                                *, n_variants: int = 5, variants: dict | None = None) -> dict:
    """Utterance-level PPC on held-out takes: the real statistic beside the model's predictive takes.

    For every statistic of :func:`utterance_stats`: the mean over held-out takes of
    the real value and of the model's (over its predictive draws), their ratio,
    the share of takes whose real value lies in the model's 90 % predictive
    interval, and the spread: ``predictive_sd`` (a take's predictive sd of the statistic, mean over takes)
    against ``real_error_rms`` (the real value's RMS distance from its predictive median); their ratio
    ``sd_over_error`` is about 1 for a calibrated predictive (1.2 when the predictive median is the
    mean of a Gaussian and the real value one of its draws: the error is then sd·√(1 + 1/S) for S draws).  ``diversity``: mean pairwise RMS among ``n_variants`` draws of a
    take, per feature, beside the spread of real repeated takes of the
    *training* sentences (:func:`bayes_sfc.evaluation.variants_eval.real_spread`); from ``variants``
    (take -> the variants of its line) where given, else from the first ``draws``.  ``tails`` (with
    ``train``): :func:`tail_checks` against the training takes' real range.
    """
    real_rows, model_rows, inside = [], [], []
    real_tail, sim_tail = [], []
    for k in keys:
        sl = fs.utterance_slice(k)
        exp = np.asarray(fs.arrays["expected"][sl], float)
        t = utterance_stats(_raw(fs, k), exp)
        sims = [utterance_stats(d, exp) for d in draws[k]]
        real_rows.append(t)
        real_tail.append(_tail_values(t, exp))
        sim_tail.append([_tail_values(x, exp) for x in sims])
        row, mrow = _take_checks(t, sims)
        model_rows.append(mrow)
        inside.append(row)
    out = {}
    for s in real_rows[0] if real_rows else []:
        r = _finite_mean([x[s] for x in real_rows])
        m = _finite_mean([x[s] for x in model_rows])
        sd = _finite_mean([x[f"{s}/sd"] for x in model_rows])
        err = np.sqrt(_finite_mean([x[f"{s}/err2"] for x in model_rows]))
        out[s] = {"real": r, "model": m, "ratio": m / r if r else float("nan"),
                  "inside_90": _finite_mean([x[s] for x in inside]),
                  "predictive_sd": sd, "real_error_rms": float(err),
                  "sd_over_error": sd / err if err > 0 else float("nan")}
    div = {}
    src = draws if variants is None else variants
    for name, cols in GROUP_COLUMNS.items():
        div[name] = _finite_mean([_pairwise_rms(src[k][:n_variants, :, cols].reshape(min(n_variants, len(src[k])), -1))
                                for k in keys])
    spreads = real_spread(fs, train)
    real_div = {g: _finite_mean([x[f] for x in spreads])
                for g, f in (("melody", "f0_st"), ("rhythm", "C"), ("energy", "energy_db"))}
    out["diversity"] = {g: {"model": div[g], "real_repeated_takes": real_div[g],
                            "ratio": div[g] / real_div[g] if real_div[g] else float("nan")} for g in div}
    out["diversity"]["n_real_repeat_groups"] = len(spreads)
    if train is not None:
        out["tails"] = tail_checks(real_tail, sim_tail, real_take_range(fs, train))
    return out
