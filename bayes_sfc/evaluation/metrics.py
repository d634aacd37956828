"""Scoring rules and error measures on masked arrays (numpy only).

Every function takes ``mask`` (True where a value was observed) so that
unvoiced nuclei never count as zeros.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from ..numeric import rmse  # noqa: F401  (re-exported: the one RMS-error implementation)

__all__ = ["rmse", "correlation", "interval_coverage", "crps_samples", "crps_gaussian", "pit_values",
           "cluster_bootstrap_interval"]


def _m(y, mask):
    y = np.asarray(y, float)
    return np.isfinite(y) if mask is None else (np.asarray(mask, bool) & np.isfinite(y))


def correlation(pred, truth, mask=None) -> float:
    m = _m(truth, mask) & np.isfinite(pred)
    if m.sum() < 3:
        return float("nan")
    return float(np.corrcoef(np.asarray(pred, float)[m], np.asarray(truth, float)[m])[0, 1])


def interval_coverage(draws, truth, mask=None, *, prob: float = 0.9) -> float:
    """Fraction of observed ``truth`` inside the central ``prob`` interval of ``draws`` (axis 0)."""
    lo, hi = np.quantile(np.asarray(draws, float), [(1 - prob) / 2, (1 + prob) / 2], axis=0)
    m = _m(truth, mask)
    t = np.asarray(truth, float)
    inside = (t >= lo) & (t <= hi)
    return float(inside[m].mean()) if m.any() else float("nan")


def crps_samples(draws, truth, mask=None) -> float:
    """Mean CRPS of the sample predictive (axis 0 draws): E|X−y| − ½E|X−X'| (sorted-sample formula)."""
    x = np.sort(np.asarray(draws, float), axis=0)
    S = x.shape[0]
    t = np.asarray(truth, float)
    term1 = np.mean(np.abs(x - t[None]), axis=0)
    i = np.arange(1, S + 1).reshape((S,) + (1,) * (x.ndim - 1))
    term2 = np.sum((2 * i - S - 1) * x, axis=0) / (S * S)   # = ½ E|X − X'|
    c = term1 - term2
    m = _m(truth, mask)
    return float(c[m].mean()) if m.any() else float("nan")


def crps_gaussian(mean, sd, truth, mask=None) -> float:
    """Mean closed-form CRPS of N(mean, sd²)."""
    t = np.asarray(truth, float)
    sd = np.maximum(np.asarray(sd, float), 1e-9)
    z = (t - mean) / sd
    c = sd * (z * (2 * stats.norm.cdf(z) - 1) + 2 * stats.norm.pdf(z) - 1 / np.sqrt(np.pi))
    m = _m(truth, mask)
    return float(np.broadcast_to(c, t.shape)[m].mean()) if m.any() else float("nan")


def pit_values(draws, truth, mask=None) -> np.ndarray:
    """Probability integral transform of each observed value under the sample predictive."""
    x = np.asarray(draws, float)
    t = np.asarray(truth, float)
    p = np.mean(x <= t[None], axis=0)
    return p[_m(truth, mask)]


def cluster_bootstrap_interval(values, clusters, *, seed: int, n_boot: int = 1000, prob: float = 0.95) -> list[float]:
    """Percentile interval of the mean of ``values``, resampling whole clusters with replacement.

    For shares over held-out takes (e.g. whether each take's utterance mean is inside its interval): the takes
    of one line (an actor's sentence) are not independent, so lines, not takes, are resampled.

    Examples
    --------
    >>> lo, hi = cluster_bootstrap_interval([1, 1, 0, 0], ["a", "a", "b", "b"], seed=0, n_boot=200)
    >>> 0.0 <= lo <= 0.5 <= hi <= 1.0
    True
    """
    v = np.asarray(values, float)
    c = np.asarray([str(x) for x in clusters], dtype=object)
    uniq = sorted(set(c.tolist()))
    if v.size == 0:
        return [float("nan"), float("nan")]
    sums = np.array([v[c == u].sum() for u in uniq])
    counts = np.array([(c == u).sum() for u in uniq], float)
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, len(uniq), size=(int(n_boot), len(uniq)))
    means = sums[pick].sum(1) / counts[pick].sum(1)
    lo, hi = np.quantile(means, [(1 - prob) / 2, (1 + prob) / 2])
    return [float(lo), float(hi)]
