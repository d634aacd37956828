"""Calibration against known truth: rank statistics and a uniformity test (SBC-style).

For every known value (e.g. a prototype delta of the embedded corpus) the rank
of the truth among ``S`` posterior draws is ``#{draws < truth}`` (ties split at
random with an explicit seed).  If the posterior is calibrated, ranks are
uniform on ``0 … S``; :func:`uniformity_test` bins them and applies Pearson's
chi-squared test (scipy).  Too many extreme ranks mean over-confidence, a hump
in the middle under-confidence.
"""

from __future__ import annotations

import numpy as np

from ..seeds import numpy_rng
from scipy import stats

__all__ = ["ranks_of_truth", "uniformity_test"]


def ranks_of_truth(draws, truth, *, seed: int = 0, key=None) -> np.ndarray:
    """Rank of each ``truth`` value among ``draws`` (axis 0), 0 … S, ties broken at random.

    The ties are broken with ``numpy.random.default_rng(seed)``, or, given ``key`` (a named JAX
    subkey of the caller's root), with :func:`bayes_sfc.seeds.numpy_rng` of it (``seed`` is then unused).

    Examples
    --------
    >>> ranks_of_truth(np.array([[0.0], [1.0], [2.0]]), np.array([1.5])).tolist()
    [2]
    """
    x = np.asarray(draws, float)
    t = np.asarray(truth, float)
    below = np.sum(x < t[None], axis=0)
    ties = np.sum(x == t[None], axis=0)
    if key is not None:
        rng = numpy_rng(key)
    else:
        rng = np.random.default_rng(seed)
    return (below + np.floor(rng.random(below.shape) * (ties + 1))).astype(int).ravel()


def uniformity_test(ranks, n_draws: int, *, bins: int = 10) -> dict:
    """Chi-squared test that ranks (0 … n_draws) are uniform; counts per bin and the p-value."""
    r = np.asarray(ranks, int)
    edges = np.linspace(0, n_draws + 1, bins + 1)
    counts, _ = np.histogram(r, bins=edges)
    expected = np.full(bins, r.size / bins)
    chi2, p = stats.chisquare(counts, expected)
    return {"counts": counts.tolist(), "chi2": float(chi2), "dof": bins - 1, "p_value": float(p),
            "fraction_extreme": float(np.mean((r < 0.05 * (n_draws + 1)) | (r > 0.95 * (n_draws + 1))))}
