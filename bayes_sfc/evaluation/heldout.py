"""Leave-sentences-out evaluation of the generators against the baseline and copy-neutral.

For each fold, the generators (Bayesian, and the deterministic baseline) are
fitted on the takes of the *training sentences* only (every actor and style),
then scored on the expressive takes of the held-out sentences: the model is
never scored on a sentence it was fitted on.  Scores pool every held-out value
(f0 over measured points only):

- RMSE of the posterior mean, of the baseline, and of "copy the neutral take's
  contour" (the neutral take of the same actor and sentence: the input a
  conversion starts from);
- coverage of the 50 % and 90 % posterior-predictive intervals, and CRPS of the
  posterior predictive vs the baseline's Gaussian (its prediction with its
  training residual sd).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import UnknownStyleError
from ..features.featureset import FeatureSet
from ..models.baseline import baseline_predict
from ..models.posterior import predict_mean_std
from ..models.take_data import GROUP_SLICES, from_model_scale, neutral_reference, paired_input
from ..models.take_posterior import predict_take
from ..seeds import subkeys
from .metrics import correlation, crps_gaussian, crps_samples, interval_coverage, rmse
from .take_eval import point_prediction

__all__ = ["sentence_folds", "FoldPredictions", "predict_heldout", "score", "GROUP_ARRAYS"]

#: feature group -> (feature-set array, mask array or None)
GROUP_ARRAYS = {"melody": ("f0", "f0_mask"), "rhythm": ("C", None), "energy": ("energy", None)}


def sentence_folds(fs: FeatureSet, *, n_folds: int, seed: int = 0) -> list[list[str]]:
    """Split the sentence ids into ``n_folds`` groups (shuffled with ``seed``)."""
    sents = sorted({u["sentence"] for u in fs.utterances})
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(sents))
    return [sorted(sents[i] for i in order[f::n_folds]) for f in range(n_folds)]


def truth_of(fs: FeatureSet, k: int, group: str) -> tuple[np.ndarray, np.ndarray]:
    arr, mname = GROUP_ARRAYS[group]
    sl = fs.utterance_slice(k)
    v = np.asarray(fs.arrays[arr][sl], float).reshape(sl.stop - sl.start, -1)
    m = np.asarray(fs.arrays[mname][sl], bool).reshape(v.shape) if mname else np.isfinite(v)
    return v, m


@dataclass
class FoldPredictions:
    """Held-out truth and predictions of one model family, keyed by feature group."""

    truth: dict = field(default_factory=dict)       # group -> list of (n, D)
    mask: dict = field(default_factory=dict)
    bayes_mean: dict = field(default_factory=dict)
    bayes_draws: dict = field(default_factory=dict)  # (S, n, D) posterior predictive (with noise)
    baselines: dict = field(default_factory=dict)     # name -> group -> list of (n, D)
    baseline_sd: dict = field(default_factory=dict)   # name -> group -> list of (n, D)
    copy_neutral: dict = field(default_factory=dict)
    ids: list = field(default_factory=list)
    skipped: list = field(default_factory=list)       # test takes left out (no neutral input for the take model)
    #: (take id, baseline name) whose baseline has no network for the take's (actor, style): NaN predictions
    no_baseline: list = field(default_factory=list)

    def add(self, name: str, group: str, value) -> None:
        getattr(self, name).setdefault(group, []).append(value)


def predict_heldout(fs: FeatureSet, post, baselines, test_utts, *, key, num_draws: int = 300,
                    take=None) -> FoldPredictions:
    # over 60 lines: a 14-line docstring (the keys); the body (~55 lines) is one loop over test takes laying every predictor's values out side by side on the same rows
    """Predictions of ``post`` (GeneratorPosterior) and of each baseline for the utterances ``test_utts``.

    ``baselines`` maps a name to a :class:`~bayes_sfc.models.baseline.BaselineModel` (or is None).
    With ``take`` (a :class:`~bayes_sfc.models.take_posterior.TakePosterior`) the Bayesian
    predictions of the acoustic groups are the take model's, from the neutral take of the
    same actor and sentence (posterior mean, and whole predictive takes as draws); a test
    take without such a neutral take is then left out for every predictor (its id goes to
    ``FoldPredictions.skipped``).

    Test take ``i`` (its position in ``test_utts``) has its own key ``fold_in(key, i)``, split into
    ``generators`` (the posterior draws of the mean), ``noise`` (the predictive noise of those draws)
    and ``take`` (the take model's predictions).
    """
    baselines = baselines or {}
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    neutral = {}
    for j, u in enumerate(fs.utterances):
        if u["style"] == fs.neutral_style:
            neutral.setdefault((u["actor"], u["sentence"]), j)
    out = FoldPredictions()
    ref = None
    if take is not None:
        ref = neutral_reference(fs)
    # acoustic groups only: visual groups are scored by the visual report (their truth is motion)
    names = [(g, spec.name) for g, spec in enumerate(post.groups) if spec.name in GROUP_ARRAYS]
    for i, k in enumerate(test_utts):
        u = fs.utterances[k]
        n = u["n_syllables"]
        kk = subkeys(jax.random.fold_in(key, i), ("generators", "noise", "take"))
        mu, sig = predict_mean_std(post, n, u["actor"], u["style"], key=kk["generators"], num_draws=num_draws)
        noise = np.asarray(jax.random.normal(kk["noise"], mu.shape))
        draws = mu + sig[:, None] * noise
        take_mean = take_draws = None
        if take is not None:
            pi = paired_input(fs, k, ref) if u["style"] in take.styles else None
            if pi is None:
                out.skipped.append(u["id"])
                continue
            take_mean, take_draws = _take_predictions(take, pi[0], u, key=kk["take"],
                                                      num_draws=num_draws)
        bpred = _baseline_predictions(baselines, u, n, shape=mu.shape[1:], out=out)
        j = neutral.get((u["actor"], u["sentence"]))
        out.ids.append(u["id"])
        for g, name in names:
            v, m = truth_of(fs, k, name)
            D = v.shape[1]
            out.add("truth", name, v)
            out.add("mask", name, m)
            if take_mean is not None:
                out.add("bayes_mean", name, take_mean[name])
                out.add("bayes_draws", name, take_draws[name])
            else:
                out.add("bayes_mean", name, mu[:, :, g, :D].mean(0))
                out.add("bayes_draws", name, draws[:, :, g, :D])
            for bname, (b, bsd) in bpred.items():
                out.baselines.setdefault(bname, {}).setdefault(name, []).append(b[:, g, :D])
                out.baseline_sd.setdefault(bname, {}).setdefault(name, []).append(np.broadcast_to(bsd[g, :D], (n, D)))
            if j is not None and fs.utterances[j]["n_syllables"] == n:
                out.add("copy_neutral", name, truth_of(fs, j, name)[0])
            else:
                out.add("copy_neutral", name, np.full((n, D), np.nan))
    return out


def _baseline_predictions(baselines: dict, u: dict, n: int, *, shape: tuple, out: FoldPredictions) -> dict:
    """Name -> (prediction (n, G, D), residual sd (G, D)) of each baseline for utterance ``u``; NaN for a
    (actor, style) a baseline never saw, recorded in ``out.no_baseline``."""
    bpred = {}
    for bname, baseline in baselines.items():
        try:
            bpred[bname] = (baseline_predict(baseline, n, u["actor"], u["style"]),
                            baseline.resid_sd[baseline.group_of(u["actor"], u["style"])])
        except UnknownStyleError:   # no training take of this (actor, style): the article cannot predict
            bpred[bname] = (np.full(shape, np.nan), np.full(shape[1:], np.nan))
            out.no_baseline.append((u["id"], bname))         # recorded: counted in the evaluation's runs
    return bpred

def _take_predictions(take, inp, u, *, key, num_draws: int) -> tuple[dict, dict]:
    """Take-model posterior mean (n, D) and predictive takes (S, n, D) per acoustic group (raw units, C).

    ``key`` is split into ``mean`` (the posterior mean's draws) and ``takes`` (the predictive takes).
    """
    actor = u["actor"] if u["actor"] in take.actors else None

    k = subkeys(key, ("mean", "takes"))
    mu = predict_take(take, inp, actor=actor, style=u["style"], key=k["mean"], kind="mean", num_draws=num_draws)
    raw = predict_take(take, inp, actor=actor, style=u["style"], key=k["takes"], kind="take",
                       num_draws=num_draws)
    m, d = point_prediction(mu, raw), from_model_scale(raw)
    return ({g: m[:, sl] for g, sl in GROUP_SLICES.items()}, {g: d[:, :, sl] for g, sl in GROUP_SLICES.items()})


def _cat(lst, axis=0):
    return np.concatenate(lst, axis=axis) if lst else np.zeros((0,))


def score(preds: list[FoldPredictions]) -> dict:
    """Pool the folds' predictions and compute every metric, per feature group."""
    res = {}
    groups = list(preds[0].truth) if preds else []
    for g in groups:
        t = _cat([x for p in preds for x in p.truth[g]])
        m = _cat([x for p in preds for x in p.mask[g]])
        bm = _cat([x for p in preds for x in p.bayes_mean[g]])
        bd = _cat([x for p in preds for x in p.bayes_draws[g]], axis=1)
        cn = _cat([x for p in preds for x in p.copy_neutral[g]])
        r = {"n_values": int(m.sum()),
             "rmse_bayes": rmse(bm, t, m), "rmse_copy_neutral": rmse(cn, t, m & np.isfinite(cn)),
             "coverage50": interval_coverage(bd, t, m, prob=0.5), "coverage90": interval_coverage(bd, t, m, prob=0.9),
             "crps_bayes": crps_samples(bd, t, m)}
        cn_ok = m & np.isfinite(cn)
        r["rmse_bayes_on_copy_rows"] = rmse(bm, t, cn_ok)
        r["corr_bayes"] = correlation(bm, t, m)
        r["corr_copy_neutral"] = correlation(cn, t, cn_ok)
        for bname in preds[0].baselines:
            bl = _cat([x for p in preds for x in p.baselines[bname][g]])
            bs = _cat([x for p in preds for x in p.baseline_sd[bname][g]])
            ok = m & np.isfinite(bl)
            z50, z90 = 0.6745, 1.6449
            r[bname] = {"n_values": int(ok.sum()), "rmse": rmse(bl, t, ok), "rmse_bayes_same_rows": rmse(bm, t, ok),
                        "corr": correlation(bl, t, ok), "corr_bayes_same_rows": correlation(bm, t, ok),
                        "crps": crps_gaussian(np.where(ok, bl, 0), np.where(ok, bs, 1), t, ok),
                        "crps_bayes_same_rows": crps_samples(bd, t, ok),
                        "coverage50": float((np.abs(t - bl) <= z50 * bs)[ok].mean()) if ok.any() else float("nan"),
                        "coverage90": float((np.abs(t - bl) <= z90 * bs)[ok].mean()) if ok.any() else float("nan")}
        res[g] = r
    return res
