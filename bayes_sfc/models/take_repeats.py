"""Repeated takes of one line: how much of a take's variation they do not share (the take share).

The take model gives every take a covariance ``B`` (take effects and the
residual path, :class:`~bayes_sfc.models.take.TakeCov`) around the contour mean.
Fitted on takes of many lines, ``B`` holds two kinds of variation: what is
particular to a *line* — how this actor says this sentence in this style,
beyond what the inputs predict — and what changes from one take of the line to
the next.  Only repeated takes of one line tell them apart: their differences
carry the second kind alone.  The model splits each group's covariance as::

    B = (1 − r) B  (shared by the takes of one line)  +  r B  (each take's own)

with one take share ``r`` per feature group (melody, rhythm, energy), so a take
alone keeps its marginal ``B`` (every interval, score and check of single takes
is unchanged), and the variants of one line (:func:`bayes_sfc.synthesis.variants.sample_variants`)
differ from each other as much as repeated takes do.

Helmert contrasts of the ``k`` takes of a line (``c_j = √(j / (j + 1)) (y_{j+1} −
mean(y_1 … y_j))``, ``j < k``) are independent, each ``N(0, r B)``; the contour
mean and everything the takes share cancel.  :func:`repeat_contrasts` builds them
from a :class:`~bayes_sfc.models.take_data.TakeData` (lines whose takes have the
same number of syllables; values every take of the line has), and
:func:`share_statistics` gives, for one posterior draw, the sufficient statistics
``(Σ cᵀ B⁻¹ c, number of values)`` per group, from which
:func:`bayes_sfc.inference.take_fit.take_share_draws` draws ``r`` exactly.
"""

from __future__ import annotations

import numpy as np

from .take import TakeConfig, _group_cov, dense_cov, layout_of
from .take_data import TakeData

__all__ = ["repeat_contrasts", "share_statistics"]


def repeat_contrasts(td: TakeData) -> dict | None:
    """Helmert contrasts of the repeated takes in ``td`` as a bucket (numpy), or None if it has none.

    The bucket has the per-take arrays :func:`~bayes_sfc.models.take._group_parts` reads (``Y`` holds the
    contrasts, ``M`` the values observed in every take of the line; ``X, XM, P`` and the indices are the first
    take's, whose neutral reference all takes of a line share), ``take`` (the take each contrast adds: the
    second of a pair), ``coef`` (contrasts, takes of ``td``: each contrast's Helmert coefficients, unit norm,
    so that a contrast's covariance is ``Σ_u coef_u² B_u`` when the takes' covariances differ, as with
    per-take residual scales) and ``n_lines``.  Lines whose takes differ in
    length (syllables merged or split by the labellers) are left out.
    """
    groups: dict = {}
    for u in range(td.length.size):
        groups.setdefault((int(td.actor[u]), int(td.sentence[u]), int(td.style[u])), []).append(u)
    rows, lines = [], 0
    for takes in groups.values():
        if len(takes) < 2 or len({int(td.length[u]) for u in takes}) > 1:
            continue
        lines += 1
        m = np.logical_and.reduce([td.M[u] for u in takes])
        for j in range(1, len(takes)):
            prev = np.mean([td.Y[u] for u in takes[:j]], axis=0)
            coef = np.zeros(td.length.size)           # c = Σ_u coef_u y_u, Σ coef² = 1
            coef[takes[:j]] = -np.sqrt(j / (j + 1.0)) / j
            coef[takes[j]] = np.sqrt(j / (j + 1.0))
            rows.append((takes[0], np.sqrt(j / (j + 1.0)) * (td.Y[takes[j]] - prev), m, takes[j], coef))
    if not rows:
        return None
    idx = np.array([r[0] for r in rows])
    n = int(td.length[idx].max())
    row = np.arange(n)[None, :] < td.length[idx, None]
    M = np.stack([r[2][:n] for r in rows]) & row[..., None]
    Y = np.where(M, np.stack([r[1][:n] for r in rows]), 0.0)
    return {"Y": Y, "M": M, "X": td.X[idx, :n], "XM": td.XM[idx, :n], "P": td.P[idx, :n], "row": row,
            "style": td.style[idx], "actor": td.actor[idx], "sentence": td.sentence[idx], "n_lines": lines,
            "take": np.array([r[3] for r in rows]), "coef": np.stack([r[4] for r in rows])}


def share_statistics(params: dict, cb: dict, config: TakeConfig, A: int, J: int) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, n)`` per group (each (G,)): ``Q = Σ cᵀ B⁻¹ c`` over the contrasts ``cb`` under one draw's take
    covariance ``B`` (numpy parameters, :func:`~bayes_sfc.models.take.derived` with ``xp=numpy``), ``n`` the
    number of contrast values.  Each contrast is ``N(0, r B)``: the log likelihood of ``r`` is
    ``−Q / (2 r) − (n / 2) log r`` plus a constant."""
    groups = layout_of(config).groups
    Q, n = np.zeros(len(groups)), np.zeros(len(groups))
    for g, (name, d0, Dg) in enumerate(groups):
        m, _, _, cov = _group_cov(g, params, cb, config, np)
        mf, B = m.reshape(m.shape[0], -1), dense_cov(cov, xp=np)
        c = np.where(mf, cb["Y"][..., d0:d0 + Dg].reshape(mf.shape), 0.0)
        L = np.linalg.cholesky(B)
        w = np.linalg.solve(L, c[..., None])[..., 0]        # unobserved rows: B = I there and c = 0
        Q[g] = float(np.sum(w ** 2))
        n[g] = float(mf.sum())
    return Q, n
