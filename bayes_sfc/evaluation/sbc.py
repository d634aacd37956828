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

__all__ = ["PROTOTYPE_KEYS", "prototype_ranks"]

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
