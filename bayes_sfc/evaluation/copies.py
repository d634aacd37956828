"""Copies through the conversion path: does rendering itself move a take's emotion?

Each real expressive take is converted onto **itself**: its own measured
per-syllable f0 points, lengthening and energy (and, for ``world_vq``, its own
voice quality) are the given contours of :func:`bayes_sfc.synthesis.convert.convert`
(``method="given"``, :func:`~bayes_sfc.evaluation.oracle.oracle_variant` of the
take onto itself), written through PSOLA, through WORLD, and through WORLD with
the voice-quality controls.  A perfect path gives the take back.

This differs from the vocoder-alone copy of ``reports/voice_quality.md`` §3 (the
take's own Praat pitch track, no time change, nothing else): here the f0 is the
stylised contour, durations come from the duration plan, energies are matched per
nucleus and the peak limiter acts, as in every conversion.  With ``world_vq`` the
voice-quality changes are taken from WORLD's unchanged copy of the take to the
take's own values, so they also undo what WORLD alone moves (its copy raises the
slope 0–500 Hz, for one).

:func:`self_copy_functionals` writes the copies and returns their eGeMAPS
functionals; :func:`copy_scores` compares them with the originals under listeners
that never heard the take's sentence.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Sequence

import numpy as np

from ..corpus.export import write_utterance_textgrid
from ..progress import bar
from ..synthesis.convert import convert, load_neutral
from .egemaps_listener import egemaps_functionals, egemaps_names, listen_egemaps, prosody_columns
from .listener import likelihood_ratio_test, scores
from .oracle import oracle_variant

__all__ = ["COPY_SETS", "self_copy_functionals", "rendered_functionals", "copy_scores"]

#: (name, vocoder, with the take's own voice quality)
COPY_SETS = (("psola", "psola", False), ("world", "world", False), ("world_vq", "world", True))


def _safe(s: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in str(s))


def self_copy_functionals(model, fs, corpus, takes: Sequence[int], *, sets=COPY_SETS, seed: int = 0,
                          progress: bool = False) -> dict:
    """eGeMAPS functionals ``{set: (len(takes), 88)}`` of every take in ``takes`` converted onto itself.

    ``model`` only carries the rendering (its phone means turn the given lengthening into durations, as in
    every conversion); its generators are not used.  ``fs`` must have voice quality for a set that asks for it.
    The copies are written in a temporary folder, removed.
    """
    return rendered_functionals(model, fs, corpus, [(k, k) for k in takes], sets=sets, seed=seed, progress=progress,
                                desc="self copies")


def rendered_functionals(model, fs, corpus, pairs: Sequence[tuple[int, int]], *, sets=COPY_SETS, seed: int = 0,
                         progress: bool = False, desc: str = "renderings") -> dict:
    """eGeMAPS functionals ``{set: (len(pairs), 88)}`` of take ``k``'s own contours rendered onto take ``onto``,
    for every ``(k, onto)`` in ``pairs`` (``onto = k``: a self copy; ``onto`` its neutral take: the oracle).

    Each set of ``sets`` is (name, vocoder, with the take's own voice quality); ``model`` only carries the
    rendering (:func:`self_copy_functionals`).  Written in a temporary folder, removed.
    """
    by_id = {u.id: u for u in corpus}
    out: dict = {name: [] for name, _, _ in sets}
    with tempfile.TemporaryDirectory(prefix="bayes_sfc_copies_") as tmp:
        for k, onto in bar(list(pairs), desc=desc, unit="take", enabled=progress):
            u = fs.utterances[k]
            utt = by_id[fs.utterances[onto]["id"]]
            tg = write_utterance_textgrid(utt, Path(tmp) / f"{_safe(utt.id)}.TextGrid")
            inp = load_neutral(utt.audio, tg, inventory=utt.inventory)
            wavs = []
            for name, vocoder, voice in sets:
                res = convert(model, wav=utt.audio, textgrid=tg, style=u["style"], samples=1, seed=seed,
                              out=Path(tmp) / f"{_safe(u['id'])}__{name}", actor=u["actor"], inventory=utt.inventory,
                              plot=False, force=True, method="given", vocoder=vocoder,
                              given=oracle_variant(fs, k, inp, voice=voice))
                wavs.append(res.out / res.manifest["variants"][0]["files"][0])
            for (name, _, _), f in zip(sets, egemaps_functionals(wavs)):
                out[name].append(f)
    return {name: np.asarray(v, float) for name, v in out.items()}


def copy_scores(X_orig: np.ndarray, X_copies: dict, *, truth: Sequence[str], speakers: Sequence[str],
                listeners: Sequence) -> dict:
    """Per copy set: how far the copies' functionals are from their originals and what a listener makes of them.

    Parameters
    ----------
    X_orig : (n, F) the originals' functionals
    X_copies : {set: (n, F)} the copies', row by row
    truth, speakers : (n,) each take's style and speaker
    listeners : (n,) the :class:`~bayes_sfc.evaluation.egemaps_listener.EgemapsListener` that scores each take
        (trained on other sentences)

    Returns
    -------
    dict
        ``original_accuracy`` and per set: mean |dz| (the listener's per-speaker z-scores; all columns, the
        prosody subset, the rest; each take's mean, averaged over takes), the median |dz| (each take's median
        over the columns, averaged: eGeMAPS's coefficients of variation blow up when a take's mean nears
        zero, and one such column can dominate the mean), the share of listener answers unchanged, the copies' accuracy and the
        likelihood-ratio test of their confusion matrix against the originals'.
    """
    names = egemaps_names()
    pros = np.array([n in set(prosody_columns(names)) for n in names])
    truth = [str(t) for t in truth]
    styles = sorted(set(truth))
    a0 = [str(listen_egemaps(lis, X_orig[i:i + 1], speakers=[s])[0])
          for i, (lis, s) in enumerate(zip(listeners, speakers))]
    conf0 = np.asarray(scores(truth, a0, styles)["confusion"])
    out = {"n_takes": len(truth), "original_accuracy": float(np.mean(np.array(a0) == np.array(truth)))}
    for name, Xc in X_copies.items():
        dz, ans = [], []
        for i, (lis, s) in enumerate(zip(listeners, speakers)):
            sd = lis.norm.sd.get(str(lis.codes.get(s, -1)), lis.norm.pooled_sd)
            dz.append(np.abs((Xc[i] - X_orig[i]) / sd))
            ans.append(str(listen_egemaps(lis, Xc[i:i + 1], speakers=[s])[0]))
        dz = np.asarray(dz)
        per_take = lambda cols: float(np.mean(np.nanmean(dz[:, cols], axis=1)))    # noqa: E731
        out[name] = {"egemaps_mean_abs_dz": per_take(slice(None)),        # mean over takes of each take's mean
                     "egemaps_mean_abs_dz_prosody": per_take(pros),
                     "egemaps_mean_abs_dz_voice_quality_spectral": per_take(~pros),
                     # robust to one functional far out (a coefficient of variation whose mean nears zero)
                     "egemaps_median_abs_dz": float(np.mean(np.nanmedian(dz, axis=1))),
                     "unchanged_answer_fraction": float(np.mean(np.array(ans) == np.array(a0))),
                     "copy_accuracy": float(np.mean(np.array(ans) == np.array(truth))),
                     "lrt_vs_original": likelihood_ratio_test(conf0,
                                                              np.asarray(scores(truth, ans, styles)["confusion"]))}
    return out
