"""Position features a word tier and the pauses give (inputs of the take model, SPEC §2).

For syllable ``i`` of an utterance, three numbers:

``word_initial``  1 if the syllable starts its word, else 0; NaN when the
                  alignment has no word tier (the model then reads 0.5, "unknown")
``word_final``    1 if the syllable ends its word, else 0; NaN without words
``to_pause``      syllables from this one to the next pause (0: a pause, or the
                  end of the utterance, follows this syllable), divided by
                  :data:`PAUSE_SCALE`; a pause is a silence of at least
                  :data:`PAUSE_MIN_S`

They are measured on the *neutral* take a conversion starts from, so the
generator reads the same inputs in training and in conversion.
"""

from __future__ import annotations

import numpy as np

__all__ = ["POSITION_NAMES", "PAUSE_MIN_S", "PAUSE_SCALE", "position_features", "model_positions"]

POSITION_NAMES = ("word_initial", "word_final", "to_pause")
#: a silence at least this long (s) counts as a pause for ``to_pause``
PAUSE_MIN_S = 0.05
#: ``to_pause`` is divided by this many syllables (keeps it near the ramps' range)
PAUSE_SCALE = 10.0


def position_features(utt) -> np.ndarray:
    """The (n, 3) position features of an :class:`~bayes_sfc.corpus.model.Utterance`.

    Examples
    --------
    >>> from bayes_sfc.corpus.model import Phone, Syllable, Utterance        # doctest: +SKIP
    >>> position_features(utt)[:, 2]                                          # doctest: +SKIP
    array([0.2, 0.1, 0. ])
    """
    syl = utt.syllables
    n = len(syl)
    out = np.full((n, 3), np.nan)
    words = [s.word for s in syl]
    if n and all(w is not None for w in words):
        w = np.asarray(words)
        out[:, 0] = np.r_[True, w[1:] != w[:-1]]
        out[:, 1] = np.r_[w[:-1] != w[1:], True]
    pause = np.array([s.pause_after >= PAUSE_MIN_S for s in syl] + [True])
    pause[n - 1] = True
    to = np.zeros(n)
    nxt = 0
    for i in range(n - 1, -1, -1):
        nxt = 0 if pause[i] else nxt + 1
        to[i] = nxt
    out[:, 2] = to / PAUSE_SCALE
    return out


def model_positions(pos: np.ndarray) -> np.ndarray:
    """Position features as the model reads them: unknown word boundaries become 0.5."""
    return np.where(np.isfinite(pos), pos, 0.5)
