"""Feature set → padded arrays for the generators, vectorised over groups.

Rows of a feature set are laid out as ``(K, N)``: K (actor, style) groups, N the
largest number of syllables of a group (shorter groups are padded, with a mask).
Every feature group (melody, rhythm, energy, later head, gaze, face) becomes one
slice of a ``(K, N, G, D)`` value array, D the widest group (narrower groups are
padded with a mask), so one model, compiled once, fits every feature group at
once.  Values are standardised per (feature group, output) with the training
rows' mean and sd; :class:`Scaler` undoes it.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from ..features.featureset import FEATURE_GROUPS, FeatureSet
from ..features.ramps import ramps_at

__all__ = ["GroupSpec", "Scaler", "GeneratorData", "group_values", "build_data", "DEFAULT_GROUPS", "VISUAL_GROUPS",
           "available_groups", "specs_for"]

DEFAULT_GROUPS = ("melody", "rhythm", "energy")


class GroupSpec(NamedTuple):
    """A feature group: its name, the feature-set array, and its output count."""

    name: str
    array: str
    dim: int


class Scaler(NamedTuple):
    mean: np.ndarray   # (G, D)
    sd: np.ndarray     # (G, D)

    def forward(self, y):
        return (y - self.mean) / self.sd

    def inverse(self, z):
        return z * self.sd + self.mean


class GeneratorData(NamedTuple):
    """Arrays the generator model consumes (all numpy; jnp-converted at fit time)."""

    X: np.ndarray          # (K, N, R) ramps
    Y: np.ndarray          # (K, N, G, D) standardised values, 0 where masked
    M: np.ndarray          # (K, N, G, D) bool: observed
    row_utt: np.ndarray    # (K, N) utterance index of each row, -1 for padding
    actor_idx: np.ndarray  # (K,)
    style_idx: np.ndarray  # (K,)
    out_mask: np.ndarray   # (G, D) bool: output exists
    actors: tuple
    styles: tuple
    groups: tuple          # of GroupSpec
    scaler: Scaler
    row_pos: np.ndarray | None = None  # (K, N) syllable position (-1, n: virtual syllables), -9 for padding


VISUAL_GROUPS = ("head", "gaze", "upper", "lower")


def group_values(fs: FeatureSet, spec: GroupSpec) -> tuple[np.ndarray, np.ndarray]:
    """(rows, dim) values and observed-mask of one feature group (rows of its own table)."""
    arr = np.asarray(fs.arrays[spec.array], dtype=float)
    v = arr.reshape(arr.shape[0], -1)
    mask_name = f"{spec.array}_mask"
    m = fs.arrays[mask_name].reshape(v.shape).astype(bool) if mask_name in fs.arrays else np.isfinite(v)
    return v, m & np.isfinite(v)


def specs_for(names: Sequence[str], fs: FeatureSet | None = None) -> tuple[GroupSpec, ...]:
    """Group specs; visual groups take their width from the feature set's ``vis_<group>`` array."""
    out = []
    for n in names:
        if n in FEATURE_GROUPS:
            arr, dim = FEATURE_GROUPS[n]
        elif n in VISUAL_GROUPS and fs is not None and f"vis_{n}" in fs.arrays:
            arr, dim = f"vis_{n}", int(fs.arrays[f"vis_{n}"].shape[1])
        else:
            known = list(FEATURE_GROUPS) + [g for g in VISUAL_GROUPS if fs is not None and f"vis_{g}" in fs.arrays]
            raise KeyError(f"unknown feature group {n!r}; known here: {', '.join(known)}")
        out.append(GroupSpec(n, arr, dim))
    return tuple(out)


def available_groups(fs: FeatureSet) -> tuple[str, ...]:
    """Acoustic groups plus the visual groups the feature set has."""
    return DEFAULT_GROUPS + tuple(g for g in VISUAL_GROUPS if f"vis_{g}" in fs.arrays)


def _row_table(fs: FeatureSet, use_visual: bool):
    """All (utterance, position) rows: acoustic row index and visual row index (-1 when absent)."""
    a_utt = fs.arrays["utt"].astype(np.int64)
    a_pos = fs.arrays["syl"].astype(np.int64)
    vis = fs.visual if use_visual else None
    if vis is not None:
        v_utt = vis.utt.astype(np.int64)
        v_pos = vis.pos.astype(np.int64)
    else:
        v_utt = v_pos = np.zeros(0, np.int64)
    code_a = a_utt * 100000 + a_pos + 1
    code_v = v_utt * 100000 + v_pos + 1
    codes = np.union1d(code_a, code_v)
    a_idx = np.full(codes.size, -1)
    v_idx = np.full(codes.size, -1)
    a_idx[np.searchsorted(codes, code_a)] = np.arange(code_a.size)
    if code_v.size:
        v_idx[np.searchsorted(codes, code_v)] = np.arange(code_v.size)
    return codes // 100000, codes % 100000 - 1, a_idx, v_idx


def build_data(fs: FeatureSet, *, utterances: Sequence[int] | None = None,
               groups: Sequence[str] = DEFAULT_GROUPS, actors: Sequence[str] | None = None,
               styles: Sequence[str] | None = None, scaler: Scaler | None = None) -> GeneratorData:
    # over 60 lines: one layout of the row table into arrays, a few lines per group
    """Lay out the rows of ``utterances`` (default all) for the generators.

    Rows are (utterance, syllable position); with visual groups, the two virtual
    syllables (positions -1 and n) are rows too, on which the acoustic groups are
    masked.  ``actors``/``styles`` fix the group index order (default: those of
    ``fs``), so that training folds and prediction agree on indices.
    """
    specs = specs_for(groups, fs)
    actors = tuple(actors or fs.actors)
    styles = tuple(styles or fs.styles)
    use_visual = any(s.name in VISUAL_GROUPS for s in specs)
    r_utt, r_pos, a_idx, v_idx = _row_table(fs, use_visual)
    use = np.ones(len(fs.utterances), bool) if utterances is None else np.isin(np.arange(len(fs.utterances)), utterances)
    row_ok = use[r_utt]
    G, D = len(specs), max(s.dim for s in specs)
    R_all = r_utt.size
    vals = np.zeros((R_all, G, D))
    obs = np.zeros((R_all, G, D), bool)
    out_mask = np.zeros((G, D), bool)
    for g, s in enumerate(specs):
        v, m = group_values(fs, s)
        idx = v_idx if s.name in VISUAL_GROUPS else a_idx
        have = idx >= 0
        vals[have, g, :s.dim] = np.where(m[idx[have]], v[idx[have]], 0.0)
        obs[have, g, :s.dim] = m[idx[have]]
        out_mask[g, :s.dim] = True
    obs &= row_ok[:, None, None]
    if scaler is None:
        cnt = np.maximum(obs.sum(0), 1)
        mean = (vals * obs).sum(0) / cnt
        sd = np.sqrt((((vals - mean) ** 2) * obs).sum(0) / cnt)
        sd = np.where(sd > 1e-8, sd, 1.0)
        scaler = Scaler(mean=np.where(out_mask, mean, 0.0), sd=np.where(out_mask, sd, 1.0))
    z = np.where(obs, scaler.forward(vals), 0.0)

    n_syl = np.array([u["n_syllables"] for u in fs.utterances])
    X_all = np.zeros((R_all, fs.arrays["ramps"].shape[1]))
    for n in np.unique(n_syl[r_utt]):
        sel = n_syl[r_utt] == n
        X_all[sel] = ramps_at(int(n), r_pos[sel])
    actor_col = np.array([u["actor"] for u in fs.utterances], dtype=object)[r_utt]
    style_col = np.array([u["style"] for u in fs.utterances], dtype=object)[r_utt]
    keys = [(a, s) for a in actors for s in styles]
    rows = [np.flatnonzero(row_ok & (actor_col == a) & (style_col == s)) for a, s in keys]
    keep = [i for i, r in enumerate(rows) if r.size]
    keys = [keys[i] for i in keep]
    rows = [rows[i] for i in keep]
    K, N = len(keys), max((r.size for r in rows), default=1)
    X = np.zeros((K, N, X_all.shape[1]))
    Y = np.zeros((K, N, G, D))
    M = np.zeros((K, N, G, D), bool)
    row_utt = np.full((K, N), -1, dtype=np.int32)
    row_pos = np.full((K, N), -9, dtype=np.int32)
    for k, r in enumerate(rows):
        X[k, :r.size] = X_all[r]
        Y[k, :r.size] = z[r]
        M[k, :r.size] = obs[r]
        row_utt[k, :r.size] = r_utt[r]
        row_pos[k, :r.size] = r_pos[r]
    return GeneratorData(X=X, Y=Y, M=M, row_utt=row_utt,
                         actor_idx=np.array([actors.index(a) for a, _ in keys], dtype=np.int32),
                         style_idx=np.array([styles.index(s) for _, s in keys], dtype=np.int32),
                         out_mask=out_mask, actors=actors, styles=styles, groups=specs, scaler=scaler,
                         row_pos=row_pos)
