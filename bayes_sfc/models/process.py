"""Take-to-take variation: how much two real takes of the same line differ (the variants' process draws).

The generators' noise sd ``sigma`` is the residual of *every* take around the
contour of its (actor, style): it holds the differences between sentences that
the ramps cannot explain as well as the differences between two takes of one
sentence.  Variants of one line should differ only by the latter (SPEC §2), so
the process draws of :mod:`bayes_sfc.synthesis.variants` use the take-to-take
sd when the training data can measure it: from every pair of repeated takes of
one (actor, sentence, style) with equal syllable counts,

    s² = mean over pairs and values of (take₁ − take₂)² / 2

per feature group and output (f0 points over voiced values only), and each
variant uses ``min(sigma, s)`` (the take-to-take variance cannot exceed the
whole residual variance).  Without repeated takes the model's ``sigma`` is the
only estimate (an upper bound) and is used as is; the model records which.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PROCESS_ARRAYS", "take_to_take_sd"]

#: feature group -> (feature-set array, mask array or None)
PROCESS_ARRAYS = {"melody": ("f0", "f0_mask"), "rhythm": ("C", None), "energy": ("energy", None)}


def take_to_take_sd(fs, utterances=None, *, min_pairs: int = 3) -> dict:
    """Per feature group: the take-to-take sd of each output, from repeated takes of ``utterances``.

    Returns ``{"sd": {group: [sd per output]} or None, "n_pairs": int, "n_values": {group: int}}``;
    ``sd`` is None when fewer than ``min_pairs`` pairs of repeated takes exist.
    """
    use = range(len(fs.utterances)) if utterances is None else utterances
    groups: dict = {}
    for k in use:
        u = fs.utterances[k]
        groups.setdefault((u["actor"], u["sentence"], u["style"], u["n_syllables"]), []).append(int(k))
    pairs = [(ks[i], ks[j]) for ks in groups.values() for i in range(len(ks)) for j in range(i + 1, len(ks))]
    out = {"n_pairs": len(pairs), "sd": None, "n_values": {}}
    if len(pairs) < min_pairs:
        return out
    sd = {}
    for g, (arr, mname) in PROCESS_ARRAYS.items():
        if arr not in fs.arrays:
            continue
        num, cnt = None, None
        for a, b in pairs:
            sa, sb = fs.utterance_slice(a), fs.utterance_slice(b)
            xa = np.asarray(fs.arrays[arr][sa], float).reshape(sa.stop - sa.start, -1)
            xb = np.asarray(fs.arrays[arr][sb], float).reshape(xa.shape)
            ok = np.isfinite(xa) & np.isfinite(xb)
            if mname:
                ok &= np.asarray(fs.arrays[mname][sa], bool).reshape(xa.shape)
                ok &= np.asarray(fs.arrays[mname][sb], bool).reshape(xa.shape)
            d2 = np.where(ok, (xa - xb) ** 2, 0.0)
            num = d2.sum(0) if num is None else num + d2.sum(0)
            cnt = ok.sum(0) if cnt is None else cnt + ok.sum(0)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.sqrt(num / (2.0 * cnt))
        sd[g] = [float(x) if np.isfinite(x) else None for x in s]
        out["n_values"][g] = int(cnt.sum())
    out["sd"] = sd
    return out
