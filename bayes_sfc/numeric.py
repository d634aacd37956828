"""Small numeric helpers shared by every layer (numpy only): the one place RMS errors are computed.

:func:`bayes_sfc.evaluation.metrics.rmse` is :func:`rmse` (re-exported beside the
other scoring rules); the synthesis and report code call these directly.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rms", "rmse"]


def rms(x) -> float:
    """Root mean square of the finite values of ``x`` (NaN when there are none).

    Examples
    --------
    >>> rms([3.0, -4.0, float("nan")])
    3.5355339059327378
    """
    d = np.asarray(x, float).ravel()
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d * d))) if d.size else float("nan")


def rmse(pred, truth, mask=None) -> float:
    """Root mean squared error over the values observed in both (finite, and ``mask`` where given); NaN when none.

    Examples
    --------
    >>> rmse([1.0, 2.0, 5.0], [1.0, 4.0, float("nan")])
    1.4142135623730951
    """
    t = np.asarray(truth, float)
    p = np.asarray(pred, float)
    m = np.isfinite(t) & np.isfinite(p)
    if mask is not None:
        m &= np.asarray(mask, bool)
    if not m.any():
        return float("nan")
    d = p[m] - t[m]
    return float(np.sqrt(np.mean(d * d)))
