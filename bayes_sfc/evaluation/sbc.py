"""Calibration against the embedded corpus's known prototypes (simulation-based calibration).

The embedded corpus is simulated: every expressive take is its neutral take
plus a known, noise-free prototype contour per (style, sentence length), plus
documented noise (``prototypes.json``).  For every (actor, style, length) the
posterior of the generators' style − neutral difference (paired draws of the
same posterior sample) should hold the prototype like any other draw: the rank
of the prototype among the draws is uniform if the posterior is calibrated
(:mod:`bayes_sfc.evaluation.calibration`).  Ranks of the syllables of one
contour are not independent, so the chi-squared p-value is optimistic about
uniformity only in the sense of counting more independent values than there
are; read the histogram with it.
"""

from __future__ import annotations

import numpy as np

from ..models.posterior import predict_mean_std
from ..seeds import subkeys
from .calibration import ranks_of_truth, uniformity_test

__all__ = ["PROTOTYPE_KEYS", "prototype_ranks", "prototype_draws_take", "prototype_ranks_take"]

#: feature group -> key of the prototype in prototypes.json
PROTOTYPE_KEYS = {"melody": "f0_delta_st_prototype", "rhythm": "deltaC_prototype",
                  "energy": "energy_delta_db_prototype"}


def prototype_ranks(post, truth: dict, *, key, num_draws: int = 199, seen_lengths=None, seed: int = 0) -> dict:
    """Rank statistics of the prototypes among posterior draws of (style − neutral), per feature group.

    Parameters
    ----------
    post : GeneratorPosterior
    truth : dict
        ``load_prototypes(corpus_dir)``.
    key : jax PRNG key
    num_draws : int
        Posterior draws per (actor, style, length); ranks run over 0 … num_draws.
    seen_lengths : set of int, optional
        Sentence lengths seen in training: ranks are also split into seen / unseen.
    seed : int
        Folded into the tie-breaking stream (0: the default stream of ``key``).

    Contour ``c`` (1, 2 … in the order of ``truth``'s takes) has its own key ``fold_in(key, c)``,
    split into ``draws`` (which posterior draws), ``predict`` (the predictions of the style and of
    neutral: the same key, paired draws) and ``ties`` (the tie-breaking of the ranks).
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    ranks = {g.name: {"seen": [], "unseen": []} for g in post.groups if g.name in PROTOTYPE_KEYS}
    done = set()
    neutral = "neutral" if "neutral" in post.styles else post.styles[0]
    for tid, t in sorted(truth["takes"].items()):
        if PROTOTYPE_KEYS["rhythm"] not in t or t["style"] not in post.styles:
            continue
        a, s, n = t["actor"], t["style"], int(t["n_syllables"])
        if (a, s, n) in done:
            continue
        done.add((a, s, n))
        kk = subkeys(jax.random.fold_in(key, len(done)), ("draws", "predict", "ties"))
        idx = np.asarray(jax.random.choice(kk["draws"], post.num_draws, (num_draws,),
                                           replace=post.num_draws < num_draws))
        actor = a if a in post.actors else None
        mu_s, _ = predict_mean_std(post, n, actor, s, key=kk["predict"], draw_indices=idx)
        mu_n, _ = predict_mean_std(post, n, actor, neutral, key=kk["predict"], draw_indices=idx)
        delta = mu_s - mu_n                                    # (S, n, G, D), paired draws
        where = "seen" if seen_lengths is None or n in seen_lengths else "unseen"
        for g, spec in enumerate(post.groups):
            if spec.name not in ranks:
                continue
            proto = np.asarray(t[PROTOTYPE_KEYS[spec.name]], float).reshape(n, -1)
            d = delta[:, :, g, :proto.shape[1]]
            ranks[spec.name][where].append(ranks_of_truth(d, proto, key=jax.random.fold_in(kk["ties"], seed)))
    out = {"num_draws": num_draws, "n_contours": len(done)}
    for g, r in ranks.items():
        allr = np.concatenate(r["seen"] + r["unseen"]) if r["seen"] or r["unseen"] else np.zeros(0, int)
        out[g] = {"all": uniformity_test(allr, num_draws) if allr.size else None,
                  **{w: (uniformity_test(np.concatenate(x), num_draws) if x else None) for w, x in r.items()},
                  "n_values": int(allr.size)}
    return out


def prototype_draws_take(fs, truth: dict, post, test, *, key, kinds=("line",), num_draws: int = 200):
    """For every held-out expressive take ``k`` of ``test`` with a known prototype (embedded corpus), the take
    model's draws minus the neutral input, beside the prototype (style − neutral, noise-free).

    Yields ``(i, k, kind, group, d, proto)``: ``d`` (S, n, Dg) draws of ``kind``
    (:func:`~bayes_sfc.models.take_posterior.predict_take`: ``"mean"``, ``"line"`` or ``"take"``) minus the
    neutral values (f0 st, C, energy dB; an unvoiced neutral f0 point is read as its utterance mean, as the
    model does), ``proto`` (n, Dg).  Take ``i`` (its place in ``test``) uses ``fold_in(key, i)`` for the mean
    and ``fold_in(fold_in(key, i), j)`` for the ``j``-th kind of ``("mean", "line", "take")`` otherwise.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    from ..models.take_data import from_model_scale, neutral_reference, paired_input
    from ..models.take_posterior import KINDS, predict_take

    ref = neutral_reference(fs)
    for i, k in enumerate(test):
        u = fs.utterances[k]
        t = truth["takes"].get(u["id"])
        if t is None or PROTOTYPE_KEYS["rhythm"] not in t or u["style"] not in post.styles:
            continue
        pi = paired_input(fs, k, ref)
        if pi is None:
            continue
        x = from_model_scale(pi[0].x[None])[0]
        for kind in kinds:
            kk = jax.random.fold_in(key, i)
            if kind != "mean":
                kk = jax.random.fold_in(kk, KINDS.index(kind))
            m = from_model_scale(predict_take(post, pi[0], actor=u["actor"], style=u["style"], key=kk, kind=kind,
                                              num_draws=num_draws))
            for name, d0, Dg in post.layout.groups:
                proto = np.asarray(t[PROTOTYPE_KEYS[name]], float).reshape(u["n_syllables"], -1)
                base = x[:, d0:d0 + Dg]
                if name == "melody":          # unvoiced neutral points: the model reads their utterance mean
                    base = np.where(np.isfinite(base), base, np.nanmean(base))
                yield i, k, kind, name, m[:, :, d0:d0 + Dg] - base[None], proto


def prototype_ranks_take(fs, truth: dict, post, test, *, key, num_draws: int = 199, seen_lengths=None) -> dict:
    """Rank statistics of the embedded corpus's known prototypes among the take model's draws of the expected
    take of each held-out line (``kind="line"``, :func:`prototype_draws_take`), per feature group.

    The take-model counterpart of :func:`prototype_ranks`: a prototype of a held-out sentence is what that
    sentence's takes average to, so with a calibrated posterior its rank among the line's draws is uniform.
    ``key`` is split into ``draws`` and ``ties``; ranks are split by whether the sentence length was seen in
    training (``seen_lengths``), as there.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    kk = subkeys(key, ("draws", "ties"))
    ranks = {name: {"seen": [], "unseen": []} for name, _, _ in post.layout.groups}
    takes = set()
    for i, k, _, name, d, proto in prototype_draws_take(fs, truth, post, test, key=kk["draws"], num_draws=num_draws):
        ok = np.isfinite(proto) & np.all(np.isfinite(d), axis=0)
        n = fs.utterances[k]["n_syllables"]
        where = "seen" if seen_lengths is None or n in seen_lengths else "unseen"
        ranks[name][where].append(ranks_of_truth(d[:, ok], proto[ok], key=jax.random.fold_in(
            jax.random.fold_in(kk["ties"], i), len(ranks[name][where]))))
        takes.add(k)
    out = {"num_draws": num_draws, "n_takes": len(takes), "kind": "line"}
    for g, r in ranks.items():
        allr = np.concatenate(r["seen"] + r["unseen"]) if r["seen"] or r["unseen"] else np.zeros(0, int)
        out[g] = {"all": uniformity_test(allr, num_draws) if allr.size else None,
                  **{w: (uniformity_test(np.concatenate(x), num_draws) if x else None) for w, x in r.items()},
                  "n_values": int(allr.size)}
    return out
