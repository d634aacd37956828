"""Posterior bands and style effects for the uncertainty notebooks.

Small helpers used by ``notebooks/01_variants.ipynb`` and
``notebooks/02_uncertainty.ipynb`` (and usable from any script):

* :func:`contour_bands` -- posterior mean and central intervals of one feature
  group's contour for a sentence of ``n`` syllables, on a time-ordered x axis
  in syllable units (melody: the 20/50/80 % nucleus points of each syllable);
* :func:`plot_band` -- draw such bands (nested, lighter for wider) on an axis;
* :func:`style_effects` -- per-draw sentence-mean shift of each style against a
  reference style, as an :class:`xarray.DataTree` with a ``posterior`` group of
  dimensions ``(sample, style)``, ready for ``arviz.plot_forest(...,
  sample_dims="sample")``.

Every function that draws takes an explicit JAX PRNG key.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from .models.posterior import POINT_COORDS, predict_contours, predict_mean_std

__all__ = ["syllable_x", "contour_bands", "plot_band", "style_effects"]


def syllable_x(n_syllables: int, group: str = "melody") -> np.ndarray:
    """x positions (syllable units, time-ordered) of a group's values for ``n_syllables`` syllables.

    Melody: ``i + 0.2, i + 0.5, i + 0.8`` for syllable ``i`` (0-based); groups with one
    value per syllable: ``i + 0.5``.
    """
    i = np.arange(n_syllables)
    if group == "melody":
        return (i[:, None] + np.asarray(POINT_COORDS)[None]).ravel()
    return i + 0.5


def contour_bands(post, n_syllables: int, *, actor: str | None, style: str, key, group: str = "melody",
                  probs=(0.5, 0.9), num_draws: int | None = 200, noise: bool = False):
    """Posterior mean and central ``probs`` intervals of one group's contour.

    Parameters
    ----------
    post : GeneratorPosterior
    n_syllables : int
        Any length (also lengths never seen in training).
    actor : str or None
        A training actor, or None for a new speaker (style-level posterior).
    style : str
    key : jax PRNG key
    group : str
        ``melody`` (semitones re register), ``rhythm`` (C) or ``energy`` (dB re register).
    probs : sequence of float
        Central interval probabilities (default 50 % and 90 %).
    num_draws : int or None
        Posterior draws resampled with ``key`` (None: all stored draws).
    noise : bool
        Include the observation noise (posterior predictive of observed values).

    Returns
    -------
    xarray.Dataset
        ``draws`` (draw, x), ``mean`` (x), ``lower`` and ``upper`` (prob, x); coordinate
        ``x`` from :func:`syllable_x`; attrs ``n_syllables``, ``style``, ``actor``, ``group``.
    """
    ds = predict_contours(post, n_syllables, actor=actor, style=style, key=key, num_draws=num_draws, noise=noise)
    v = np.asarray(ds[group].values, float)
    if v.ndim == 3 and group != "melody":
        raise ValueError(f"group {group!r} has several channels; bands are for melody, rhythm or energy")
    v = v.reshape(v.shape[0], -1)
    probs = np.asarray(probs, float)
    lo = np.quantile(v, (1 - probs) / 2, axis=0)
    hi = np.quantile(v, (1 + probs) / 2, axis=0)
    x = syllable_x(n_syllables, group)
    return xr.Dataset({"draws": (("draw", "x"), v), "mean": (("x",), v.mean(0)),
                       "lower": (("prob", "x"), lo), "upper": (("prob", "x"), hi)},
                      coords={"x": x, "prob": probs, "draw": np.arange(v.shape[0])},
                      attrs={"n_syllables": int(n_syllables), "style": style, "actor": actor or "(new speaker)",
                             "group": group, "noise": bool(noise)})


def plot_band(ax, bands, *, offset: float = 0.0, color="C0", label: str | None = None, mean: bool = True):
    """Draw the nested intervals of :func:`contour_bands` (widest lightest) and the mean on ``ax``.

    ``offset`` shifts the x axis (to lay several sentences side by side, as in the
    article's Fig. 4).  Returns ``ax``.
    """
    x = bands["x"].values + offset
    order = np.argsort(bands["prob"].values)[::-1]
    for j, k in enumerate(order):
        p = float(bands["prob"].values[k])
        ax.fill_between(x, bands["lower"].values[k], bands["upper"].values[k], color=color, lw=0,
                        alpha=0.18 + 0.17 * j, label=None if label is None else f"{label} {p:.0%}")
    if mean:
        ax.plot(x, bands["mean"].values, color=color, lw=1.4,
                label=None if label is None else f"{label} mean")
    return ax


def style_effects(post, *, n_syllables: int, actor: str | None, key, num_draws: int = 200,
                  reference: str = "neutral", styles=None):
    """Sentence-mean shift of each style against ``reference``, per posterior draw.

    For each of ``num_draws`` posterior draws (the same draws, and for a new speaker
    the same actor-level offset, for every style) the noise-free contour of a
    sentence of ``n_syllables`` syllables is averaged over syllables (and melody
    points), and the reference style's average is subtracted.

    Returns
    -------
    xarray.DataTree
        Group ``posterior`` with ``f0_shift_st`` (semitones), ``energy_shift_db``
        (dB) and ``lengthening_shift`` (C), each of dimensions ``(sample, style)``,
        for every style but the reference (present groups only).
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax

    post.check_style(reference)
    styles = [s for s in (styles or post.styles) if s != reference]
    k_pick, k_pred = jax.random.split(key)
    idx = np.asarray(jax.random.choice(k_pick, post.num_draws, (num_draws,), replace=num_draws > post.num_draws))

    def sentence_means(style):
        raw, _ = predict_mean_std(post, n_syllables, actor, style, key=k_pred, draw_indices=idx)
        out = {}
        for g, spec in enumerate(post.groups):
            if spec.name in ("melody", "energy", "rhythm"):
                out[spec.name] = raw[:, :, g, :spec.dim].mean(axis=(1, 2))
        return out

    ref = sentence_means(reference)
    per = [sentence_means(s) for s in styles]
    names = {"melody": "f0_shift_st", "energy": "energy_shift_db", "rhythm": "lengthening_shift"}
    data = {names[g]: (("sample", "style"), np.stack([p[g] - ref[g] for p in per], axis=1)) for g in ref}
    ds = xr.Dataset(data, coords={"sample": np.arange(len(idx)), "style": styles},
                    attrs={"n_syllables": int(n_syllables), "actor": actor or "(new speaker)",
                           "reference": reference})
    return xr.DataTree.from_dict({"posterior": ds})
