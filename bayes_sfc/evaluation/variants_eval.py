"""How good and how varied are N variants of one line, measured back from their audio.

Every contour here is *measured* on audio (the converted variants, re-extracted
with the real takes' rulers, and the real takes), so the figures describe what
a listener hears, not what the generators asked for.  For a converted line
(neutral input of one actor and sentence, target style) and every real take of
the same actor, sentence and style with the same syllable count:

- ``error_i``: RMS difference between variant ``i`` and the real take (f0 in
  semitones over syllables voiced in both, lengthening coefficient C, nucleus
  energy in dB), averaged over the real takes;
- ``mean_of_n``: mean of ``error_i`` over the N variants; ``best_of_n``: the
  smallest ``error_i`` (an oracle: it picks with the answer known);
- ``of_mean``: error of the mean contour of the N variants;
- ``baseline`` / ``copy_neutral``: the error of the deterministic baseline's
  conversion / of the neutral input itself;
- ``diversity``: mean pairwise RMS distance among the N variants.

The *real spread* is the mean pairwise RMS distance between repeated real
takes of one (actor, sentence, style) with equal syllable counts, over the
whole corpus (training sentences too: it describes the actors, not a model).
The diversity ratio is mean diversity / mean real spread: 1 means the variants
differ from one another as much as an actor's repeated takes do.
"""

from __future__ import annotations

import warnings

import numpy as np

from .metrics import rmse as _rms

__all__ = ["FEATURES", "variant_rows", "real_spread", "summarise_variants"]

#: reported feature -> feature-set array
FEATURES = {"f0_st": "f0", "C": "C", "energy_db": "energy"}


def _take(fs, k: int, arr: str) -> np.ndarray:
    return np.asarray(fs.arrays[arr][fs.utterance_slice(k)], float).ravel()


def _pairwise(xs: list[np.ndarray]) -> float:
    d = [_rms(xs[i], xs[j]) for i in range(len(xs)) for j in range(i + 1, len(xs))]
    d = [x for x in d if np.isfinite(x)]
    return float(np.mean(d)) if d else float("nan")


def variant_rows(fs, fs_conv, conv_meta: list[dict], *, variants: str = "converted", baseline: str = "baseline"
                 ) -> list[dict]:
    """One row per converted (input, style): errors against the real takes, and diversity.

    ``conv_meta[i]["method"]`` names the set of conversion ``i``: the rows describe
    the set ``variants``, compared with the set ``baseline``.
    """
    groups: dict = {}
    for i, m in enumerate(conv_meta):
        if m["method"] in (variants, baseline):
            groups.setdefault((m["input"], m["style"]), {"bayes": [], "baseline": []})[
                "bayes" if m["method"] == variants else "baseline"].append(i)
    rows = []
    for (k, style), idx in sorted(groups.items()):
        if not idx["bayes"]:
            continue
        u = fs.utterances[k]
        n = u["n_syllables"]
        # a written variant is compared syllable by syllable: one that measures back at another syllable count
        # than its input (its TextGrid re-syllabified differently) is left out of the figures and counted
        same = [i for i in idx["bayes"] if fs_conv.utterances[i]["n_syllables"] == n]
        idx = {"bayes": same, "baseline": [i for i in idx["baseline"] if fs_conv.utterances[i]["n_syllables"] == n]}
        reals = [j for j, r in enumerate(fs.utterances) if r["actor"] == u["actor"] and r["sentence"] == u["sentence"]
                 and r["style"] == style and r["n_syllables"] == n]
        row = {"input": u["id"], "actor": u["actor"], "sentence": u["sentence"], "style": style,
               "n_variants": len(same), "n_real": len(reals),
               "n_variants_other_syllable_count": len(groups[(k, style)]["bayes"]) - len(same)}
        if not same:
            rows.append({**row, **{name: {"diversity": float("nan")} for name in FEATURES}})
            continue
        for name, arr in FEATURES.items():
            var = [_take(fs_conv, i, arr) for i in idx["bayes"]]
            r = {"diversity": _pairwise(var)}
            if reals:
                real = [_take(fs, j, arr) for j in reals]

                def err(x):
                    e = [_rms(x, y) for y in real]
                    return float(np.nanmean(e)) if np.isfinite(e).any() else float("nan")

                errs = np.array([err(x) for x in var])
                with warnings.catch_warnings():      # a syllable unvoiced in every variant has no mean
                    warnings.simplefilter("ignore", RuntimeWarning)
                    mean_contour = np.nanmean(np.stack(var), axis=0) if var else None
                r.update(mean_of_n=float(np.nanmean(errs)) if np.isfinite(errs).any() else float("nan"),
                         best_of_n=float(np.nanmin(errs)) if np.isfinite(errs).any() else float("nan"),
                         of_mean=err(mean_contour) if mean_contour is not None else float("nan"),
                         copy_neutral=err(_take(fs, k, arr)),
                         baseline=err(_take(fs_conv, idx["baseline"][0], arr)) if idx["baseline"] else float("nan"))
            row[name] = r
        rows.append(row)
    return rows


def real_spread(fs, utterances=None) -> list[dict]:
    """Mean pairwise distance between repeated real takes of one (actor, sentence, style) (of ``utterances``)."""
    groups: dict = {}
    use = None if utterances is None else set(int(k) for k in utterances)
    for k, u in enumerate(fs.utterances):
        if use is not None and k not in use:
            continue
        groups.setdefault((u["actor"], u["sentence"], u["style"], u["n_syllables"]), []).append(k)
    out = []
    for (a, s, st, n), ks in sorted(groups.items()):
        if len(ks) < 2:
            continue
        out.append({"actor": a, "sentence": s, "style": st, "n_takes": len(ks),
                    **{name: _pairwise([_take(fs, k, arr) for k in ks]) for name, arr in FEATURES.items()}})
    return out


def _mean(xs) -> float:
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.mean(xs)) if xs else float("nan")


def summarise_variants(rows: list[dict], spreads: list[dict]) -> dict:
    """Means over lines of every figure, per feature, and the diversity / real-spread ratio."""
    seen, uniq = set(), []
    for x in spreads:            # folds of one corpus repeat the same real groups
        key = (x["actor"], x["sentence"], x["style"])
        if key not in seen:
            seen.add(key)
            uniq.append(x)
    scored = [r for r in rows if r["n_real"]]
    out = {"n_lines": len(rows), "n_lines_with_real_take": len(scored), "n_real_repeat_groups": len(uniq),
           "n_variants": max((r["n_variants"] for r in rows), default=0),
           "n_variants_other_syllable_count": sum(r.get("n_variants_other_syllable_count", 0) for r in rows)}
    for name in FEATURES:
        d = {k: _mean(r[name].get(k) for r in scored)
             for k in ("mean_of_n", "of_mean", "best_of_n", "baseline", "copy_neutral")}
        d["diversity"] = _mean(r[name]["diversity"] for r in rows)
        d["real_spread"] = _mean(x[name] for x in uniq)
        d["diversity_ratio"] = (d["diversity"] / d["real_spread"]
                                if np.isfinite(d["real_spread"]) and d["real_spread"] > 0 else float("nan"))
        out[name] = d
    return out
