"""Figures shared by the CLI, notebooks and reports (matplotlib; the caller picks the backend, headless machines get Agg)."""

from __future__ import annotations

import numpy as np

from .features.acoustic import POINTS
from .features.featureset import FeatureSet
from .models.posterior import POINT_COORDS, predict_contours

__all__ = ["style_f0_by_length", "posterior_bands"]


def style_f0_by_length(fs: FeatureSet, *, lengths=None, max_panels: int = 12):
    """One panel per style: mean stylised f0 (st re register) against position, a line per syllable count.

    Each syllable contributes its 20/50/80 % points; means are over actors and
    takes, over measured (unmasked) values.
    """
    # lazy: pyplot at call time, so that importing this module leaves matplotlib's backend unchosen
    import matplotlib.pyplot as plt

    styles = fs.styles[:max_panels]
    n_syl = np.array([u["n_syllables"] for u in fs.utterances])[fs.arrays["utt"]]
    if lengths is None:
        lengths = sorted(set(n_syl.tolist()))
    cmap = plt.get_cmap("viridis")
    ncol = min(4, len(styles))
    nrow = int(np.ceil(len(styles) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.8 * nrow), sharex=True, sharey=True,
                             squeeze=False)
    style_col = fs.column("style")
    f0 = fs.arrays["f0"]
    pts = np.asarray(fs.meta.get("settings", {}).get("points", POINTS))
    top = max(lengths) if lengths else 1
    for ax, s in zip(axes.flat, styles):
        for n in lengths:
            sel = (style_col == s) & (n_syl == n)
            if not sel.any():
                continue
            syl = fs.arrays["syl"][sel]
            vals = f0[sel]
            mean = np.array([[np.nanmean(vals[syl == i, j]) if np.isfinite(vals[syl == i, j]).any() else np.nan
                              for j in range(vals.shape[1])] for i in range(n)])
            x = (np.arange(n)[:, None] + pts[None, :]).ravel()
            ax.plot(x, mean.ravel(), "-", color=cmap(n / max(top, 1)), lw=1.2, label=f"{n}")
        ax.set_title(s, fontsize=10)
        ax.axhline(0, color="0.7", lw=0.6)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(styles):]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("f0 (st re register)")
    for ax in axes[-1]:
        ax.set_xlabel("syllable")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(vmin=min(lengths or [1]), vmax=top))
    fig.colorbar(sm, ax=axes, shrink=0.8, label="syllables in sentence")
    fig.suptitle(f"mean stylised f0 by style and sentence length — {fs.meta.get('corpus', '')}")
    return fig


def posterior_bands(post, *, n_syllables: int, actor: str | None, key, styles=None, group: str = "melody",
                    prob: float = 0.9, num_draws: int = 200):
    """Posterior mean and central ``prob`` band of one feature group for each style, one panel per style."""
    # lazy: pyplot at call time, so that importing this module leaves matplotlib's backend unchosen
    import matplotlib.pyplot as plt

    styles = list(styles or post.styles)
    ncol = min(4, len(styles))
    nrow = int(np.ceil(len(styles) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.8 * nrow), sharex=True, sharey=True, squeeze=False)
    lo_q, hi_q = (1 - prob) / 2, (1 + prob) / 2
    for i, (ax, s) in enumerate(zip(axes.flat, styles)):
        # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
        import jax

        ds = predict_contours(post, n_syllables, actor=actor, style=s, key=jax.random.fold_in(key, i),
                              num_draws=num_draws)
        v = ds[group].values
        if v.ndim == 3:     # (draw, syllable, point) -> time-ordered points
            x = (np.arange(n_syllables)[:, None] + np.asarray(POINT_COORDS)[None]).ravel()
            v = v.reshape(v.shape[0], -1)
        else:
            x = np.arange(n_syllables) + 0.5
        lo, hi = np.quantile(v, [lo_q, hi_q], axis=0)
        ax.fill_between(x, lo, hi, color="C0", alpha=0.3, lw=0, label=f"{int(prob * 100)} % band")
        ax.plot(x, v.mean(0), color="C0", lw=1.5, label="posterior mean")
        ax.set_title(s, fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(styles):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{group}: posterior of the generators, {n_syllables} syllables, actor {actor or '(new)'}")
    fig.tight_layout()
    return fig
