"""Figures shared by the CLI, notebooks and reports (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .features.featureset import FeatureSet
from .io import atomic_path

__all__ = ["style_f0_by_length", "save_figure"]


def save_figure(fig, path: str | Path, *, dpi: int = 110) -> Path:
    """Save ``fig`` atomically (PNG unless the suffix says otherwise) and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png", metadata={"Software": None}
                    if path.suffix in ("", ".png") else None)
    plt.close(fig)
    return path


def style_f0_by_length(fs: FeatureSet, *, lengths=None, max_panels: int = 12):
    """One panel per style: mean stylised f0 (st re register) against position, a line per syllable count.

    Each syllable contributes its 20/50/80 % points; means are over actors and
    takes, over measured (unmasked) values.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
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
    pts = np.asarray(fs.meta.get("settings", {}).get("points", (0.2, 0.5, 0.8)))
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
