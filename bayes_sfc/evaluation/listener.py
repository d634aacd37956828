"""An automatic listener: a classifier of the style of a take from sentence-level prosody.

It stands in for the article's raters.  Each take is described by statistics
measured on its *audio* (through :func:`bayes_sfc.features.extract.extract_features`):

==================  ===========================================================
feature             definition
==================  ===========================================================
``f0_mean``         mean stylised f0 over measured points (st re the actor's register)
``f0_sd``           sd of those points (st)
``f0_range``        95th − 5th percentile of those points (st)
``f0_slope``        least-squares slope of the mean f0 of each syllable over relative position (st)
``f0_final``        mean f0 of the last syllable minus the take's mean (st)
``energy_mean``     mean nucleus energy re the actor's register (dB)
``energy_sd``       sd of nucleus energies (dB)
``C_mean``          mean lengthening coefficient
``C_sd``            sd of the lengthening coefficients
``C_final``         lengthening coefficient of the last syllable
``rate``            syllables per second of speech (pauses included)
``pause_ratio``     pause time / speech time
==================  ===========================================================

The classifier is scikit-learn's standardised multinomial logistic regression
(:class:`sklearn.linear_model.LogisticRegression` in a pipeline with
:class:`sklearn.preprocessing.StandardScaler`), trained on real expressive takes.
:func:`likelihood_ratio_test` is the article's test that two sets of listener
responses (e.g. to synthetic and to real takes) follow the same multinomial.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple, Sequence

import numpy as np
from scipy import stats
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import confusion_matrix, f1_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from ..features.featureset import FeatureSet

__all__ = ["LISTENER_FEATURES", "take_statistics", "Listener", "train_listener", "listen", "scores",
           "likelihood_ratio_test", "lr_test_bootstrap", "accuracy_ratio_bootstrap"]

LISTENER_FEATURES = ("f0_mean", "f0_sd", "f0_range", "f0_slope", "f0_final", "energy_mean", "energy_sd", "C_mean",
                     "C_sd", "C_final", "rate", "pause_ratio")


def take_statistics(fs: FeatureSet, utterances: Sequence[int] | None = None) -> np.ndarray:
    """(takes, len(LISTENER_FEATURES)) statistics of the given utterances (default all)."""
    ks = range(len(fs.utterances)) if utterances is None else utterances
    a = fs.arrays
    rows = []
    for k in ks:
        sl = fs.utterance_slice(k)
        f0 = np.asarray(a["f0"][sl], float)
        fm = f0[np.isfinite(f0)]
        with np.errstate(all="ignore"), warnings.catch_warnings():   # a fully unvoiced syllable has no mean
            warnings.simplefilter("ignore", RuntimeWarning)
            syl_f0 = np.nanmean(f0, axis=1) if f0.size else np.zeros(0)
        rel = np.asarray(a["ramps"][sl][:, 2], float)
        ok = np.isfinite(syl_f0)
        slope = float(np.polyfit(rel[ok], syl_f0[ok], 1)[0]) if ok.sum() >= 2 else 0.0
        mean = float(fm.mean()) if fm.size else 0.0
        e = np.asarray(a["energy"][sl], float)
        C = np.asarray(a["C"][sl], float)
        b = np.asarray(a["bounds"][sl], float)
        p = np.asarray(a["pause_after"][sl], float)
        span = float(b[-1, 1] - b[0, 0]) if len(b) else 1.0
        rows.append([mean, float(fm.std()) if fm.size else 0.0,
                     float(np.percentile(fm, 95) - np.percentile(fm, 5)) if fm.size else 0.0, slope,
                     float(syl_f0[-1] - mean) if ok.size and ok[-1] else 0.0, float(e.mean()), float(e.std()),
                     float(C.mean()), float(C.std()), float(C[-1]), len(C) / max(span, 1e-3),
                     float(p.sum()) / max(span - float(p.sum()), 1e-3)])
    return np.asarray(rows, float)


class Listener(NamedTuple):
    model: object          # sklearn pipeline
    styles: tuple


def train_listener(X: np.ndarray, y: Sequence[str], *, seed: int = 0) -> Listener:
    clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000, random_state=seed))
    clf.fit(np.asarray(X, float), list(y))
    return Listener(model=clf, styles=tuple(clf.classes_))


def listen(listener: Listener, X: np.ndarray) -> np.ndarray:
    """The listener's answers (style labels)."""
    return np.asarray(listener.model.predict(np.asarray(X, float)))


def scores(truth: Sequence[str], answers: Sequence[str], styles: Sequence[str]) -> dict:
    """Per-style F1, macro-F1 and the confusion matrix (rows: true style, columns: answer)."""
    styles = list(styles)
    f1 = f1_score(list(truth), list(answers), labels=styles, average=None, zero_division=0)
    acc = float(np.mean(np.asarray(list(truth), dtype=object) == np.asarray(list(answers), dtype=object))) \
        if len(truth) else float("nan")
    return {"f1": {s: float(v) for s, v in zip(styles, f1)}, "macro_f1": float(np.mean(f1)), "accuracy": acc,
            "confusion": confusion_matrix(list(truth), list(answers), labels=styles).tolist(), "labels": styles}


def likelihood_ratio_test(counts_a: np.ndarray, counts_b: np.ndarray) -> dict:
    """G-test that two response-count tables (rows: true style, columns: answer) share one multinomial per row.

    ``G = 2 Σ O log(O / E)`` over both tables, with E from the pooled rows; degrees of
    freedom ``Σ_rows (non-empty answer columns − 1)``; p from the chi-squared law.
    """
    A, B = np.asarray(counts_a, float), np.asarray(counts_b, float)
    G, dof = 0.0, 0
    for a, b in zip(A, B):
        if a.sum() == 0 or b.sum() == 0:
            continue
        pooled = (a + b) / (a.sum() + b.sum())
        cols = pooled > 0
        for obs, n in ((a, a.sum()), (b, b.sum())):
            e = n * pooled[cols]
            o = obs[cols]
            nz = o > 0
            G += 2.0 * float(np.sum(o[nz] * np.log(o[nz] / e[nz])))
        dof += int(cols.sum()) - 1
    p = float(stats.chi2.sf(G, dof)) if dof > 0 else float("nan")
    return {"G": G, "dof": dof, "p_value": p}


def _line_resamples(lines_a, lines_b, *, seed: int, n_boot: int):
    """``n_boot`` bootstrap resamples of whole lines shared by two response sets: yields the row indices of
    each set (the same draw of lines for both), skipping a draw that leaves either set empty."""
    rng = np.random.default_rng(seed)
    la, lb = np.asarray(lines_a, dtype=object), np.asarray(lines_b, dtype=object)
    uniq = sorted(set(la.tolist()) | set(lb.tolist()))
    ia = {c: np.flatnonzero(la == c) for c in uniq}
    ib = {c: np.flatnonzero(lb == c) for c in uniq}
    for _ in range(int(n_boot)):
        pick = rng.choice(len(uniq), len(uniq), replace=True)
        sa = np.concatenate([ia[uniq[i]] for i in pick]).astype(int)
        sb = np.concatenate([ib[uniq[i]] for i in pick]).astype(int)
        if sa.size and sb.size:
            yield sa, sb


def lr_test_bootstrap(truth_a, answers_a, lines_a, truth_b, answers_b, lines_b, styles, *, seed: int = 0,
                      n_boot: int = 1000, prob: float = 0.95) -> dict:
    """Bootstrap interval of the G statistic of :func:`likelihood_ratio_test`, resampling whole lines.

    Responses of one line (one sentence of one actor: its real takes, or its
    conversions) are not independent, so lines — not responses — are drawn with
    replacement, the same draw of lines for both tables.  Returns G's percentile
    interval and the share of resamples with ``p > 0.05``.
    """
    styles = list(styles)
    ta, aa, tb, ab = (np.asarray(x, dtype=object) for x in (truth_a, answers_a, truth_b, answers_b))
    Gs, ps = [], []
    for sa, sb in _line_resamples(lines_a, lines_b, seed=seed, n_boot=n_boot):
        r = likelihood_ratio_test(confusion_matrix(ta[sa].tolist(), aa[sa].tolist(), labels=styles),
                                  confusion_matrix(tb[sb].tolist(), ab[sb].tolist(), labels=styles))
        Gs.append(r["G"])
        ps.append(r["p_value"])
    if not Gs:
        return {"n_boot": 0}
    lo, hi = np.quantile(Gs, [(1 - prob) / 2, (1 + prob) / 2])
    return {"n_boot": len(Gs), "n_lines": len(set(map(str, lines_a)) | set(map(str, lines_b))),
            "G_interval": [float(lo), float(hi)], "prob": prob,
            "share_p_above_0.05": float(np.mean(np.asarray(ps) > 0.05))}


def accuracy_ratio_bootstrap(truth_a, answers_a, lines_a, truth_b, answers_b, lines_b, *, seed: int = 0,
                             n_boot: int = 1000, prob: float = 0.95, at_least: float = 0.9) -> dict:
    """Bootstrap interval of accuracy(a) / accuracy(b), resampling whole lines (as :func:`lr_test_bootstrap`).

    E.g. ``a`` the converted variants (every variant, each with its line), ``b`` the oracle stimuli of the
    same lines.  Returns the percentile interval of the ratio and the share of resamples in which it is
    at least ``at_least``; resamples where ``b`` is never right are left out.

    Examples
    --------
    >>> r = accuracy_ratio_bootstrap(["x", "y"], ["x", "x"], ["l1", "l2"], ["x", "y"], ["x", "y"], ["l1", "l2"],
    ...                              n_boot=200)
    >>> 0.0 <= r["ratio_interval"][0] <= 0.5 <= r["ratio_interval"][1] <= 1.0
    True
    """
    ra = np.asarray(truth_a, dtype=object) == np.asarray(answers_a, dtype=object)
    rb = np.asarray(truth_b, dtype=object) == np.asarray(answers_b, dtype=object)
    ratios = [ra[sa].mean() / rb[sb].mean() for sa, sb in _line_resamples(lines_a, lines_b, seed=seed, n_boot=n_boot)
              if rb[sb].any()]
    if not ratios:
        return {"n_boot": 0}
    lo, hi = np.quantile(ratios, [(1 - prob) / 2, (1 + prob) / 2])
    return {"n_boot": len(ratios), "n_lines": len(set(map(str, lines_a)) | set(map(str, lines_b))),
            "ratio_interval": [float(lo), float(hi)], "prob": prob, "at_least": at_least,
            "share_at_least": float(np.mean(np.asarray(ratios) >= at_least))}
