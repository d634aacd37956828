"""The voice-quality take model on held-out sentences, against the simple anchors.

For each leave-sentences-out fold the voice-quality take model
(:data:`bayes_sfc.models.take.VOICE`) is fitted on the training sentences and
predicts every held-out expressive take from its neutral take.  Per output
(alpha ratio, HNR, formant mean, envelope coefficients 1–4, slope 0–500 Hz), on the same held-out nuclei:

- RMSE of the posterior mean, of a **constant per (actor, style)** (the
  training takes' mean) and of **neutral + the group's mean shift** (the held-out
  take's neutral value plus the training takes' mean expressive − neutral
  difference of its (actor, style));
- 50 % and 90 % coverage of the predictive intervals of whole new takes
  (``kind="take"``), per nucleus and for utterance means;
- CRPS of the predictive draws (lower is better).

Examples
--------
>>> res = voice_heldout(fs, n_folds=4, seed=0)          # doctest: +SKIP
>>> res["rmse"]["alpha_ratio_db"]                        # doctest: +SKIP
"""

from __future__ import annotations

import numpy as np

from ..features.featureset import FeatureSet
from ..inference.fit import voice_config
from ..inference.take_fit import TAKE_STEPS, fit_take, shared_shape
from ..models.take import VOICE
from ..models.take_data import build_take_data, neutral_reference, paired_input, voice_values
from ..models.take_posterior import predict_take
from ..numeric import rmse
from ..progress import bar
from .heldout import sentence_folds
from .take_eval import sentence_splits

__all__ = ["voice_heldout", "crps_draws", "prototype_coverage_voice"]


def crps_draws(draws: np.ndarray, y: np.ndarray) -> float:
    """Mean CRPS of draws (S, n) for values ``y`` (n,): ``E|X − y| − ½ E|X − X'|`` (sorted-draw form)."""
    d = np.sort(np.asarray(draws, float), axis=0)
    S = d.shape[0]
    term1 = np.mean(np.abs(d - y[None]), axis=0)
    w = (2 * np.arange(1, S + 1) - S - 1) / (S * S)
    term2 = np.sum(w[:, None] * d, axis=0)
    return float(np.mean(term1 - term2))


def _anchors(fs: FeatureSet, train: list, ref: dict) -> tuple[dict, dict]:
    """Per (actor, style): the training takes' mean voice quality, and their mean expressive − neutral shift."""
    vals, shifts = {}, {}
    for k in train:
        u = fs.utterances[k]
        if u["style"] == fs.neutral_style:
            continue
        pi = paired_input(fs, k, ref, VOICE)
        sl = fs.utterance_slice(k)
        y = voice_values(fs.arrays["vq"][sl], fs.arrays["vq_mask"][sl])
        g = (u["actor"], u["style"])
        vals.setdefault(g, []).append(y)
        if pi is not None:
            shifts.setdefault(g, []).append(y - pi[0].x)
    mean = {g: np.nanmean(np.concatenate(v), axis=0) for g, v in vals.items()}
    shift = {g: np.nanmean(np.concatenate(v), axis=0) for g, v in shifts.items()}
    return mean, shift


def voice_heldout(fs: FeatureSet, *, n_folds: int = 4, seed: int = 0, steps: int | None = None,
                  num_draws: int = 200, progress: bool = False) -> dict:
    """Fit and score the voice-quality take model on leave-sentences-out folds (module docstring)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    folds = sentence_folds(fs, n_folds=n_folds, seed=seed)
    acc = {"rows": {name: {"truth": [], "mean": [], "constant": [], "shift": []} for name in VOICE.outputs},
           "cov": {p: [] for p in ("cov50", "cov90", "utt_cov50", "utt_cov90")},
           "crps": {name: [] for name in VOICE.outputs}, "n_test": 0}
    ref_all = neutral_reference(fs)
    splits = sentence_splits(fs, folds)
    tds = [build_take_data(fs, utterances=train, layout=VOICE) for train, _ in splits]
    shape = shared_shape(tds)                     # every fold padded to one shape: one compiled program
    for f, (train, test) in enumerate(bar(splits, desc="voice folds", enabled=progress)):
        post, _ = fit_take(tds[f], key=jax.random.fold_in(jax.random.PRNGKey(seed), f), config=voice_config(None),
                           steps=TAKE_STEPS if steps is None else steps, num_draws=num_draws, pad_to=shape)
        anchors = _anchors(fs, train, neutral_reference(fs, among=set(train)))
        for k in test:
            u = fs.utterances[k]
            pi = paired_input(fs, k, ref_all, VOICE)
            if u["style"] == fs.neutral_style or u["style"] not in post.styles or pi is None:
                continue
            _score_take(post, fs, k, pi[0], anchors, acc, key=jax.random.fold_in(jax.random.PRNGKey(seed + 1), k))
    out = {"n_folds": n_folds, "seed": seed, "held_out_takes": acc["n_test"], "rmse": {}, "n_values": {}, "crps": {}}
    for name, r in acc["rows"].items():
        tr = np.concatenate(r["truth"])
        out["n_values"][name] = int(tr.size)
        e = {k: rmse(np.concatenate(r[k]), tr) for k in ("mean", "constant", "shift")}
        out["rmse"][name] = {**e, "ratio_to_best_anchor": e["mean"] / min(e["constant"], e["shift"])}
        out["crps"][name] = float(np.sum(acc["crps"][name]) / tr.size)
    out["coverage"] = {p: float(np.mean(np.concatenate(v))) for p, v in acc["cov"].items()}
    return out


def _score_take(post, fs: FeatureSet, k: int, inp, anchors: tuple, acc: dict, *, key) -> None:
    """Add held-out take ``k``'s posterior mean, anchors, interval hits and CRPS to ``acc`` (in place)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    const, shift = anchors
    u = fs.utterances[k]
    sl = fs.utterance_slice(k)
    y = voice_values(fs.arrays["vq"][sl], fs.arrays["vq_mask"][sl])
    actor = u["actor"] if u["actor"] in post.actors else None
    m = predict_take(post, inp, actor=actor, style=u["style"], key=key, kind="mean").mean(0)
    takes = predict_take(post, inp, actor=actor, style=u["style"], key=jax.random.fold_in(key, 1), kind="take")
    g = (u["actor"], u["style"])
    acc["n_test"] += 1
    for d, name in enumerate(VOICE.outputs):
        ok = np.isfinite(y[:, d])
        if not ok.any():
            continue
        base = np.where(np.isfinite(inp.x[:, d]), inp.x[:, d], np.nanmean(inp.x[:, d]))
        r = acc["rows"][name]
        r["truth"].append(y[ok, d])
        r["mean"].append(m[ok, d])
        r["constant"].append(np.full(ok.sum(), const.get(g, np.full(VOICE.n_out, np.nan))[d]))
        r["shift"].append(base[ok] + shift.get(g, np.full(VOICE.n_out, np.nan))[d])
        t = takes[:, ok, d]
        for p, lo, hi in (("cov50", 25, 75), ("cov90", 5, 95)):
            a, b = np.percentile(t, [lo, hi], axis=0)
            acc["cov"][p].append(((y[ok, d] >= a) & (y[ok, d] <= b)).astype(float))
            ua, ub = np.percentile(t.mean(1), [lo, hi])
            acc["cov"]["utt_" + p].append(np.array([float(ua <= y[ok, d].mean() <= ub)]))
        acc["crps"][name].append(crps_draws(t, y[ok, d]) * ok.sum())


def prototype_coverage_voice(fs: FeatureSet, truth: dict, test_sentences, *, seed: int = 0, steps: int | None = None,
                             num_draws: int = 200) -> dict:
    # over 60 lines: an 18-line docstring (the four intervals, and why the target is a take without its offset); the body (~47 lines) is one loop over the held-out takes
    """Known voice-quality prototypes of the embedded corpus (``synthetic-vq``) against the voice-quality take model.

    The model is fitted on the takes of the sentences not in ``test_sentences``; for every held-out
    expressive take, the draws of its contour mean's alpha ratio minus the neutral take's (``kind="mean"``:
    no sentence or take effects; ``coverage*``), of the expected take of its line (``kind="line"``: a fresh
    sentence × style effect; ``coverage*_line``: what the takes of a new sentence
    average to) and of whole new takes (``kind="take"``; ``coverage*_take``), against the known prototype
    delta: the take's alpha ratio with its style's noise-free tilt (``prototypes.json``,
    ``takes[id]["voice"]["alpha_ratio_db_prototype"]``) minus the neutral take's.

    That prototype is the written take with one thing removed, its tilt's take offset: it keeps the take's own
    f0 and timing (what PSOLA does to the spectrum differs from nucleus to nucleus and take to take) and each
    vowel's own response to the tilt.  So its interval is that of a whole new take without its take offset
    (``kind="take_no_offset"``; ``coverage*_take_no_offset``), and ``within_take`` says how much of it varies
    from nucleus to nucleus inside a take, which no line-level interval can hold.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    test_sentences = set(test_sentences)
    train = [k for k, u in enumerate(fs.utterances) if u["sentence"] not in test_sentences]
    td = build_take_data(fs, utterances=train, layout=VOICE)
    post, _ = fit_take(td, key=jax.random.PRNGKey(seed), config=voice_config(None),
                       steps=TAKE_STEPS if steps is None else steps, num_draws=num_draws)
    ref = neutral_reference(fs)
    hits = {kind: {0.5: [], 0.9: []} for kind in ("mean", "line", "take_no_offset", "take")}
    parts: dict = {"tilt": [], "psola": [], "line": [], "proto": []}
    per_style: dict = {}
    train_proto: dict = {}
    n_takes = 0
    for k, u in enumerate(fs.utterances):
        t = truth["takes"].get(u["id"], {}).get("voice")
        pi = paired_input(fs, k, ref, VOICE)
        if u["style"] == fs.neutral_style or t is None or pi is None or u["style"] not in post.styles:
            continue
        x = pi[0].x[:, 0]
        proto = np.asarray(t["alpha_ratio_db_prototype"], float) - x
        if u["sentence"] not in test_sentences:       # the training sentences' prototype deltas, for comparison
            train_proto.setdefault(u["style"], []).append(proto[np.isfinite(proto)])
            continue
        n_takes += 1
        untilted = np.asarray(t["alpha_ratio_db_untilted"], float) - x
        tilt_part = proto - untilted
        d = _kind_draws(post, pi[0], u, seed=seed, k=k, num_draws=num_draws)
        ok = np.isfinite(proto) & np.all([np.isfinite(v).all(0) for v in d.values()], axis=0)
        _add_hits(hits, d, proto, ok)
        for name, v in (("tilt", tilt_part), ("psola", untilted), ("line", d["line"].mean(0)), ("proto", proto)):
            parts[name].append(v[ok] - v[ok].mean())       # within the take: about the take's own mean
        r = per_style.setdefault(u["style"], {"proto": [], "tilt": [], "model": [], "line": [], "tilts": []})
        r["proto"].append(proto[ok])
        r["tilt"].append(tilt_part[ok])
        r["model"].append(d["mean"][:, ok])
        r["line"].append(d["line"][:, ok])
        r["tilts"].append(float(t["tilt_db_per_oct_prototype"]))
    styles = _style_summary(per_style)
    for st, r in styles.items():
        r["prototype_delta_train"] = (float(np.mean(np.concatenate(train_proto[st]))) if st in train_proto
                                      else float("nan"))
    cov = {f"coverage{int(100 * p)}{'' if kind == 'mean' else '_' + kind}": _share(v)
           for kind, h in hits.items() for p, v in h.items()}
    return {"n_takes": n_takes, "n_nuclei": int(sum(len(v) for v in hits["mean"][0.9])),
            "n_train_sentences": len({fs.utterances[k]["sentence"] for k in train}), **cov,
            "tilt_take_sd": float(truth.get("voice_quality", {}).get("tilt_take_sd", float("nan"))),
            "within_take": _within_take(parts), "styles": styles}


def _kind_draws(post, inp, u: dict, *, seed: int, k: int, num_draws: int) -> dict:
    """Per kind of :func:`~bayes_sfc.models.take_posterior.predict_take`, the draws of take ``u``'s (index ``k``)
    alpha ratio minus the neutral take's (S', n); kind ``j`` of :data:`_KIND_STREAMS` with key
    ``fold_in(PRNGKey(seed + j), k)``."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    x = inp.x[:, 0]
    return {kind: predict_take(post, inp, actor=u["actor"], style=u["style"],
                               key=jax.random.fold_in(jax.random.PRNGKey(seed + j), k), kind=kind,
                               num_draws=num_draws)[:, :, 0] - x[None]
            for kind, j in _KIND_STREAMS.items()}


#: the key stream of each kind of draws in :func:`prototype_coverage_voice`
_KIND_STREAMS = {"mean": 1, "line": 3, "take": 2, "take_no_offset": 4}


def _within_take(parts: dict) -> dict:
    """How the prototype deltas vary from nucleus to nucleus inside a take (each about its take's mean): the rms of
    the tilt's part, of PSOLA's part (the take without its tilt minus the neutral) and of the prototype, and the
    correlation of the line's expected take (posterior mean) with each."""
    v = {k: np.concatenate(a) if a else np.zeros(0) for k, a in parts.items()}
    if v["proto"].size < 3:
        return {}
    rms = {f"rms_{k}": float(np.sqrt(np.mean(v[k] ** 2))) for k in ("tilt", "psola", "proto", "line")}
    flat = lambda a: np.std(a) <= 1e-9      # noqa: E731  (no correlation with a constant)
    corr = {f"corr_line_{k}": float("nan") if flat(v["line"]) or flat(v[k])
            else float(np.corrcoef(v["line"], v[k])[0, 1]) for k in ("tilt", "psola", "proto")}
    return {**rms, **corr}


def _add_hits(hits: dict, draws: dict, proto: np.ndarray, ok: np.ndarray) -> None:
    """Append, per kind of draws and interval (50 %, 90 %), whether each prototype value ``proto[ok]`` lies inside."""
    for kind, v in draws.items():
        for p, lo, hi in ((0.5, 0.25, 0.75), (0.9, 0.05, 0.95)):
            a, b = np.quantile(v[:, ok], [lo, hi], axis=0)
            hits[kind][p].append((proto[ok] >= a) & (proto[ok] <= b))


def _share(hits: list) -> float:
    """The share of True among the arrays ``hits`` (NaN for none)."""
    v = np.concatenate(hits) if hits else np.zeros(0, bool)
    return float(v.mean()) if v.size else float("nan")


def _style_summary(per_style: dict) -> dict:
    """Per style: its tilt, the mean prototype delta and its tilt part, and the model's mean shift (posterior
    mean, 90 % interval over draws of the contour mean and of the line's expected take, whether the
    prototype's mean lies inside)."""
    styles = {}
    for s, r in sorted(per_style.items()):
        md = np.concatenate(r["model"], axis=1).mean(1)          # per draw: the style's mean shift over nuclei
        ml = np.concatenate(r["line"], axis=1).mean(1)
        proto = float(np.mean(np.concatenate(r["proto"])))
        lo, hi = (float(v) for v in np.quantile(md, [0.05, 0.95]))
        llo, lhi = (float(v) for v in np.quantile(ml, [0.05, 0.95]))
        styles[s] = {"tilt_db_per_oct": float(np.mean(r["tilts"])), "prototype_delta": proto,
                     "tilt_part": float(np.mean(np.concatenate(r["tilt"]))), "model_delta": float(md.mean()),
                     "model_delta_90": [lo, hi], "prototype_inside_90": bool(lo <= proto <= hi),
                     "line_delta_90": [llo, lhi], "prototype_inside_90_line": bool(llo <= proto <= lhi)}
    return styles
