"""Position ramps: the inputs of the contour generators (SPEC §1).

For syllable ``i`` (0-based) of a sentence of ``n`` syllables the generator sees
three numbers:

``from_start``  ``i / RAMP_SCALE``          syllables already said
``to_end``      ``(n - 1 - i) / RAMP_SCALE`` syllables still to come
``relative``    ``(i + 0.5) / n``            where in the sentence, in (0, 1)

Visual features add two *virtual syllables* (250 ms before and after the
utterance, SPEC §1) at positions ``i = -1`` and ``i = n``; the same formulas
extend to them (:func:`ramps_at`).

``RAMP_SCALE`` (10 syllables) keeps the absolute ramps near the logistic units'
useful range for the article's 1–21-syllable sentences.  ``from_start + to_end``
encodes the length, so a generator fitted on some lengths can be asked for
others.  The article's ramps count syllables from the start and to the end and
add a position relative to the end; ours are the same information, scaled.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RAMP_SCALE", "RAMP_NAMES", "ramps", "ramps_at"]

RAMP_SCALE = 10.0
RAMP_NAMES = ("from_start", "to_end", "relative")


def ramps(n: int, *, scale: float = RAMP_SCALE) -> np.ndarray:
    """The (n, 3) ramp matrix of a sentence of ``n`` syllables.

    Examples
    --------
    >>> ramps(3)
    array([[0.        , 0.2       , 0.16666667],
           [0.1       , 0.1       , 0.5       ],
           [0.2       , 0.        , 0.83333333]])
    """
    if n < 1:
        raise ValueError("a sentence has at least one syllable")
    i = np.arange(n, dtype=float)
    return np.stack([i / scale, (n - 1 - i) / scale, (i + 0.5) / n], axis=1)


def ramps_at(n: int, positions, *, scale: float = RAMP_SCALE) -> np.ndarray:
    """Ramps of the syllables at ``positions`` (0-based; -1 and n are the virtual syllables)."""
    if n < 1:
        raise ValueError("a sentence has at least one syllable")
    i = np.asarray(positions, dtype=float)
    return np.stack([i / scale, (n - 1 - i) / scale, (i + 0.5) / n], axis=1)
