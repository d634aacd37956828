"""Syllable correspondence between two takes of one sentence whose syllabifications differ.

Used by the paired features (:func:`bayes_sfc.features.voice_quality.paired_differential`),
the take model's inputs (:mod:`bayes_sfc.models.take_data`, which re-exports it) and the
oracle conversions (:mod:`bayes_sfc.evaluation.oracle`).
"""

from __future__ import annotations

import difflib
from typing import Sequence

import numpy as np

__all__ = ["align_syllables"]


def align_syllables(target: Sequence[str], source: Sequence[str]) -> np.ndarray:
    """Index into ``source`` of the syllable each ``target`` syllable corresponds to.

    Examples
    --------
    >>> align_syllables(["a", "b", "c"], ["a", "b", "c"]).tolist()
    [0, 1, 2]
    >>> align_syllables(["heu", "te", "a", "bend"], ["heute", "abend"]).tolist()
    [0, 0, 1, 1]
    """
    nt, ns = len(target), len(source)
    if nt == ns:
        return np.arange(nt)
    out = np.full(nt, -1)
    sm = difflib.SequenceMatcher(a=list(target), b=list(source), autojunk=False)
    for a, b, size in sm.get_matching_blocks():
        out[a:a + size] = np.arange(b, b + size)
    # unmatched stretches: the same relative position within the source's unmatched stretch
    i = 0
    while i < nt:
        if out[i] >= 0:
            i += 1
            continue
        j = i
        while j < nt and out[j] < 0:
            j += 1
        lo = out[i - 1] + 1 if i > 0 else 0
        hi = out[j] - 1 if j < nt else ns - 1
        if hi < lo:           # nothing left between the neighbours: take the nearer neighbour
            hi = lo = min(max(lo - 1, 0), ns - 1)
        for k in range(i, j):
            out[k] = lo + int(np.floor((k - i + 0.5) / (j - i) * (hi - lo + 1)))
        i = j
    return np.clip(out, 0, ns - 1)
