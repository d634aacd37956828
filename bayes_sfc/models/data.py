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

__all__ = ["GroupSpec", "Scaler", "GeneratorData", "group_values", "build_data", "DEFAULT_GROUPS"]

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


def group_values(fs: FeatureSet, spec: GroupSpec) -> tuple[np.ndarray, np.ndarray]:
    """(S, dim) values and observed-mask of one feature group."""
    v = np.asarray(fs.arrays[spec.array], dtype=float).reshape(len(fs), -1)
    mask_name = f"{spec.array}_mask"
    m = fs.arrays[mask_name].reshape(len(fs), -1).astype(bool) if mask_name in fs.arrays else np.isfinite(v)
    return v, m & np.isfinite(v)


def specs_for(names: Sequence[str]) -> tuple[GroupSpec, ...]:
    out = []
    for n in names:
        if n not in FEATURE_GROUPS:
            raise KeyError(f"unknown feature group {n!r}; known: {', '.join(FEATURE_GROUPS)}")
        arr, dim = FEATURE_GROUPS[n]
        out.append(GroupSpec(n, arr, dim))
    return tuple(out)


def build_data(fs: FeatureSet, *, utterances: Sequence[int] | None = None,
               groups: Sequence[str] = DEFAULT_GROUPS, actors: Sequence[str] | None = None,
               styles: Sequence[str] | None = None, scaler: Scaler | None = None) -> GeneratorData:
    """Lay out the rows of ``utterances`` (default all) for the generators.

    ``actors``/``styles`` fix the group index order (default: those of ``fs``), so
    that training folds and prediction agree on indices.
    """
    specs = specs_for(groups)
    actors = tuple(actors or fs.actors)
    styles = tuple(styles or fs.styles)
    use = np.ones(len(fs.utterances), bool) if utterances is None else np.isin(np.arange(len(fs.utterances)), utterances)
    row_ok = use[fs.arrays["utt"]]
    G, D = len(specs), max(s.dim for s in specs)
    vals = np.zeros((len(fs), G, D))
    obs = np.zeros((len(fs), G, D), bool)
    out_mask = np.zeros((G, D), bool)
    for g, s in enumerate(specs):
        v, m = group_values(fs, s)
        vals[:, g, :s.dim] = np.where(m, v, 0.0)
        obs[:, g, :s.dim] = m
        out_mask[g, :s.dim] = True
    obs &= row_ok[:, None, None]
    if scaler is None:
        cnt = np.maximum(obs.sum(0), 1)
        mean = (vals * obs).sum(0) / cnt
        sd = np.sqrt((((vals - mean) ** 2) * obs).sum(0) / cnt)
        sd = np.where(sd > 1e-8, sd, 1.0)
        scaler = Scaler(mean=np.where(out_mask, mean, 0.0), sd=np.where(out_mask, sd, 1.0))
    z = np.where(obs, scaler.forward(vals), 0.0)

    actor_col, style_col = fs.column("actor"), fs.column("style")
    keys = [(a, s) for a in actors for s in styles]
    rows = [np.flatnonzero(row_ok & (actor_col == a) & (style_col == s)) for a, s in keys]
    keep = [i for i, r in enumerate(rows) if r.size]
    keys = [keys[i] for i in keep]
    rows = [rows[i] for i in keep]
    K, N = len(keys), max((r.size for r in rows), default=1)
    X = np.zeros((K, N, fs.arrays["ramps"].shape[1]))
    Y = np.zeros((K, N, G, D))
    M = np.zeros((K, N, G, D), bool)
    row_utt = np.full((K, N), -1, dtype=np.int32)
    for k, r in enumerate(rows):
        X[k, :r.size] = fs.arrays["ramps"][r]
        Y[k, :r.size] = z[r]
        M[k, :r.size] = obs[r]
        row_utt[k, :r.size] = fs.arrays["utt"][r]
    return GeneratorData(X=X, Y=Y, M=M, row_utt=row_utt,
                         actor_idx=np.array([actors.index(a) for a, _ in keys], dtype=np.int32),
                         style_idx=np.array([styles.index(s) for _, s in keys], dtype=np.int32),
                         out_mask=out_mask, actors=actors, styles=styles, groups=specs, scaler=scaler)
