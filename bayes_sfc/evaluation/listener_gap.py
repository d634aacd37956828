"""Which prosodic statistics keep a stimulus set from being recognised by the automatic listener?

The project's listener (:mod:`bayes_sfc.evaluation.listener`) knows a style by the statistics of its
training takes.  For a set of stimuli (the converted variants, the oracle) and each statistic of
:data:`~bayes_sfc.evaluation.listener.LISTENER_FEATURES`, with the listener of the run held fixed:

- ``bias``: per style, the stimuli's mean of the statistic minus the training takes' mean, in units of
  the training takes' sd within that style (NaN where that sd is 0);
- ``corrected``: the listener's accuracy on the stimuli with that statistic's per-style mean moved to
  the training takes' (each stimulus keeps its deviation from its style's mean, every other statistic
  its value);
- ``all_corrected``: the accuracy with every statistic's per-style mean moved.

A gap carried by one statistic shows as one large rise in ``corrected``; a gap spread over many as
small rises each and a large one in ``all_corrected``.  The corrections read only the training takes
(what the listener was trained on) and the styles the stimuli were asked for, never a held-out take.
They say where the stimuli's style means sit, not how to reach them: a style mean moved to the
training takes' can overshoot what a held-out sentence would have.

Counts are kept per run (a fold) and pooled by :func:`pool_gaps`.

Examples
--------
>>> import numpy as np
>>> from bayes_sfc.evaluation.listener import train_listener
>>> Xt = np.array([[0.0, 0.0], [0.2, 0.1], [2.0, 0.0], [2.2, 0.1]])
>>> lis = train_listener(Xt, ["a", "a", "b", "b"])
>>> X = np.array([[1.2, 0.0], [1.4, 0.1]])          # both asked for "a", both heard nearer "b"
>>> g = gap_counts(lis, X, ["a", "a"], Xt, ["a", "a", "b", "b"], names=("x", "y"))
>>> g["correct"], g["corrected"]["x"], g["all_corrected"]
(0, 2, 2)
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .listener import LISTENER_FEATURES, Listener, listen

__all__ = ["gap_counts", "pool_gaps"]


def _style_moments(X: np.ndarray, styles: np.ndarray) -> dict:
    """Per style: (mean, sd) of every column of ``X`` over the rows of that style."""
    return {s: (X[styles == s].mean(0), X[styles == s].std(0)) for s in np.unique(styles)}


def gap_counts(listener: Listener, X: np.ndarray, styles: Sequence[str], X_train: np.ndarray,
               train_styles: Sequence[str], *, names: Sequence[str] = LISTENER_FEATURES) -> dict:
    """One run's counts for :func:`pool_gaps` (module docstring).

    Parameters
    ----------
    listener : Listener
        The run's listener.
    X : (n, F) statistics of the stimuli; ``styles`` (n,) the style each was made for.
    X_train : (m, F) statistics of the listener's training takes; ``train_styles`` (m,) their styles.
    names : the F statistics' names.

    Returns
    -------
    dict
        ``n``, ``correct``; ``corrected`` (name → correct answers with that statistic's style means
        moved), ``all_corrected``; ``bias_sum`` (style → F sums over the stimuli of the standardised bias,
        NaN where undefined) and ``n_style`` (style → stimuli), for pooling.  A style the training takes
        do not have is left uncorrected.
    """
    X, Xt = np.asarray(X, float), np.asarray(X_train, float)
    st, stt = np.asarray(styles, str), np.asarray(train_styles, str)
    if X.shape[1] != len(names) or Xt.shape[1] != len(names):
        raise ValueError(f"statistics have {X.shape[1]} and {Xt.shape[1]} columns, names {len(names)}")
    ref = _style_moments(Xt, stt)
    shift = np.zeros_like(X)                        # per stimulus: its style's training mean − the stimuli's mean
    bias_sum, n_style = {}, {}
    for s in np.unique(st):
        if s not in ref:
            continue
        rows = st == s
        mean, sd = ref[s]
        shift[rows] = mean - X[rows].mean(0)
        with np.errstate(divide="ignore", invalid="ignore"):
            b = np.where(sd > 0, (X[rows].mean(0) - mean) / sd, np.nan)
        bias_sum[str(s)] = (b * rows.sum()).tolist()
        n_style[str(s)] = int(rows.sum())
    correct = lambda Z: int(np.sum(listen(listener, Z) == st))       # noqa: E731
    corrected = {}
    for j, name in enumerate(names):
        Z = X.copy()
        Z[:, j] += shift[:, j]
        corrected[str(name)] = correct(Z)
    return {"n": int(len(st)), "correct": correct(X), "corrected": corrected, "all_corrected": correct(X + shift),
            "bias_sum": bias_sum, "n_style": n_style, "names": [str(n) for n in names]}


def pool_gaps(parts: Sequence[dict]) -> dict:
    """Pool runs' :func:`gap_counts`: accuracies (``accuracy``, ``corrected``, ``all_corrected``) over every
    stimulus, and the per-style bias (style → F values), the mean over the stimuli of that style."""
    parts = [p for p in parts if p and p["n"]]
    if not parts:
        return {}
    n = sum(p["n"] for p in parts)
    names = parts[0]["names"]
    bias, n_style = {}, {}
    for p in parts:
        for s, v in p["bias_sum"].items():
            bias[s] = bias.get(s, np.zeros(len(names))) + np.asarray(v, float)
            n_style[s] = n_style.get(s, 0) + p["n_style"][s]
    return {"n": n, "accuracy": sum(p["correct"] for p in parts) / n,
            "corrected": {k: sum(p["corrected"][k] for p in parts) / n for k in names},
            "all_corrected": sum(p["all_corrected"] for p in parts) / n, "names": names,
            "bias": {s: (bias[s] / n_style[s]).tolist() for s in sorted(bias)}, "n_style": n_style}
