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

import numpy as np

from ..features.featureset import FeatureSet
from ..models.take_data import from_model_scale, neutral_reference, paired_input
from .metrics import crps_samples, rmse

__all__ = ["anchor_predictions", "energy_score", "take_fold", "score_fold_rows", "GROUP_COLUMNS"]

#: feature group -> columns of the (n, 5) raw layout (f0 ×3, C, energy)
GROUP_COLUMNS = {"melody": slice(0, 3), "rhythm": slice(3, 4), "energy": slice(4, 5)}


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


def anchor_predictions(fs: FeatureSet, train: list[int], test: list[int]) -> dict:
    """``constant`` and ``neutral_shift`` predictions (n, 5) raw for each test take with a neutral input."""
    ref = neutral_reference(fs)
    cons, shift = {}, {}
    for k in train:
        u = fs.utterances[k]
        if u["style"] == fs.neutral_style:
            continue
        y = _raw(fs, k)
        cons.setdefault((u["actor"], u["style"]), []).append(y)
        pi = paired_input(fs, k, ref)
        if pi is not None:
            x = from_model_scale(pi[0].x)
            xbar = np.nanmean(x[:, :3]) if np.isfinite(x[:, :3]).any() else 0.0
            x[:, :3] = np.where(np.isfinite(x[:, :3]), x[:, :3], xbar)
            shift.setdefault((u["actor"], u["style"]), []).append(y - x)
    c_mean = {g: np.nanmean(np.concatenate(v), axis=0) for g, v in cons.items()}
    s_mean = {g: np.nanmean(np.concatenate(v), axis=0) for g, v in shift.items()}
    out = {"constant": {}, "neutral_shift": {}}
    for k in test:
        u = fs.utterances[k]
        g = (u["actor"], u["style"])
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


def take_fold(fs: FeatureSet, post, test: list[int], *, key, num_draws: int = 200, new_actor: bool = False) -> dict:
    """Take-model posterior mean and predictive take draws (raw, C scale) for each test take with an input."""
    import jax

    from ..models.take_posterior import predict_take

    ref = neutral_reference(fs)
    mean, draws = {}, {}
    for i, k in enumerate(test):
        u = fs.utterances[k]
        pi = paired_input(fs, k, ref)
        if u["style"] == fs.neutral_style or pi is None or u["style"] not in post.styles:
            continue
        actor = None if new_actor else u["actor"]
        kk = jax.random.fold_in(key, i)
        m = predict_take(post, pi[0], actor=actor, style=u["style"], key=kk, kind="mean", num_draws=num_draws)
        d = predict_take(post, pi[0], actor=actor, style=u["style"], key=jax.random.fold_in(kk, 1), kind="take",
                         num_draws=num_draws)
        mean[k] = from_model_scale(m).mean(0)
        draws[k] = from_model_scale(d)
    return {"mean": mean, "draws": draws}


def score_fold_rows(fs: FeatureSet, preds: dict, draws: dict, keys: list[int]) -> dict:
    """Pooled scores over ``keys`` (test takes every predictor covers): RMSE per predictor and group,
    and for each set of draws CRPS, energy score and coverage (syllables, utterance means)."""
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
                cov_u = []
                for k in keys:
                    tk = truth[k][:, cols]
                    okk = np.isfinite(tk)
                    if not okk.any():
                        continue
                    um = np.array([x[okk].mean() for x in dd[k][:, :, cols]])
                    a, b = np.quantile(um, [(1 - prob) / 2, (1 + prob) / 2])
                    cov_u.append(a <= tk[okk].mean() <= b)
                r[f"utt_coverage{int(prob * 100)}_{dname}"] = float(np.mean(cov_u))
        out[gname] = r
    return out


def _ramps_predictions(fs: FeatureSet, post, baselines: dict, test: list[int], *, key, num_draws: int) -> dict:
    """Posterior-mean and draws of the ramps-only generators, and the baselines' contours, as (n, 5) raw."""
    import jax

    from ..errors import UnknownStyleError
    from ..models.baseline import baseline_predict
    from ..models.posterior import predict_mean_std

    names = {s.name: g for g, s in enumerate(post.groups)}
    out = {"previous": {}, "previous_draws": {}, **{b: {} for b in baselines}}

    def as5(a):          # (..., n, G, D) -> (..., n, 5)
        return np.concatenate([a[..., names["melody"], :3], a[..., names["rhythm"], :1],
                               a[..., names["energy"], :1]], axis=-1)

    for i, k in enumerate(test):
        u = fs.utterances[k]
        if u["style"] == fs.neutral_style:
            continue
        kk = jax.random.fold_in(key, i)
        mu, sig = predict_mean_std(post, u["n_syllables"], u["actor"], u["style"], key=kk, num_draws=num_draws)
        noise = np.asarray(jax.random.normal(jax.random.fold_in(kk, 1), mu.shape))
        out["previous"][k] = as5(mu).mean(0)
        out["previous_draws"][k] = as5(mu + sig[:, None] * noise)
        for b, base in baselines.items():
            try:
                out[b][k] = as5(baseline_predict(base, u["n_syllables"], u["actor"], u["style"]))
            except UnknownStyleError:
                out[b][k] = np.full((u["n_syllables"], 5), np.nan)
    return out


def compare_on_folds(fs: FeatureSet, folds: list[list[str]], *, seed: int = 0, steps: int = 1500,
                     take_steps: int | None = None, num_draws: int = 200, baseline_steps: int = 1500,
                     config=None, new_actor: bool = False, progress: bool = False) -> dict:
    """Leave-sentences-out comparison of every predictor (module docstring) on the same held-out values.

    Returns the pooled scores (:func:`score_fold_rows`), the number of takes scored and timings.
    """
    import time

    import jax

    from ..inference.fit import fit_generators
    from ..inference.take_fit import fit_take
    from ..models.baseline import fit_baseline
    from ..models.data import build_data
    from ..models.take import TakeConfig
    from ..models.take_data import build_take_data

    preds: dict = {}
    draws: dict = {}
    keys: list[int] = []
    timing = {"take_fit_s": [], "previous_fit_s": [], "baseline_fit_s": []}
    for f, held in enumerate(folds):
        kf = jax.random.fold_in(jax.random.PRNGKey(seed), f)
        k_take, k_prev, k_base, k_pred = jax.random.split(kf, 4)
        train = [k for k, u in enumerate(fs.utterances) if u["sentence"] not in held]
        test = [k for k, u in enumerate(fs.utterances) if u["sentence"] in held]
        t0 = time.perf_counter()
        post, _ = fit_take(build_take_data(fs, utterances=train), key=k_take, config=config or TakeConfig(),
                           steps=take_steps or steps, num_draws=num_draws, progress=progress)
        timing["take_fit_s"].append(time.perf_counter() - t0)
        data = build_data(fs, utterances=train, groups=("melody", "rhythm", "energy"), actors=fs.actors,
                          styles=fs.styles)
        t0 = time.perf_counter()
        prev, _ = fit_generators(data, key=k_prev, steps=steps, num_draws=num_draws)
        timing["previous_fit_s"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        bases = {"baseline": fit_baseline(data, key=k_base, steps=baseline_steps)}
        timing["baseline_fit_s"].append(time.perf_counter() - t0)
        bases["baseline_wd1e-2"] = fit_baseline(data, key=k_base, steps=baseline_steps, weight_decay=1e-2)
        an = anchor_predictions(fs, train, test)
        tk = take_fold(fs, post, test, key=jax.random.fold_in(k_pred, 0), num_draws=num_draws, new_actor=new_actor)
        rp = _ramps_predictions(fs, prev, bases, test, key=jax.random.fold_in(k_pred, 1), num_draws=num_draws)
        for k in tk["mean"]:
            if k not in an["constant"]:
                continue
            keys.append(k)
            for name, p in (("constant", an["constant"]), ("neutral_shift", an["neutral_shift"]),
                            ("baseline", rp["baseline"]), ("baseline_wd1e-2", rp["baseline_wd1e-2"]),
                            ("previous", rp["previous"]), ("take", tk["mean"])):
                preds.setdefault(name, {})[k] = p[k]
            draws.setdefault("take", {})[k] = tk["draws"][k]
            draws.setdefault("previous", {})[k] = rp["previous_draws"][k]
    return {"scores": score_fold_rows(fs, preds, draws, keys), "n_takes": len(keys),
            "folds": [list(f) for f in folds], "timing": timing}
