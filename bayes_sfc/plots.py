"""Figures shared by the CLI, notebooks and reports (matplotlib; the caller picks the backend, headless machines get Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .features.featureset import FeatureSet
from .io import atomic_path

__all__ = ["style_f0_by_length", "save_figure"]


def save_figure(fig, path: str | Path, *, dpi: int = 110) -> Path:
    """Save ``fig`` atomically (PNG unless the suffix says otherwise) and close it (if pyplot manages it)."""
    import sys

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png", metadata={"Software": None}
                    if path.suffix in ("", ".png") else None)
    if "matplotlib.pyplot" in sys.modules:      # a figure made without pyplot needs no closing
        sys.modules["matplotlib.pyplot"].close(fig)
    return path


def style_f0_by_length(fs: FeatureSet, *, lengths=None, max_panels: int = 12):
    """One panel per style: mean stylised f0 (st re register) against position, a line per syllable count.

    Each syllable contributes its 20/50/80 % points; means are over actors and
    takes, over measured (unmasked) values.
    """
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


def posterior_bands(post, *, n_syllables: int, actor: str | None, key, styles=None, group: str = "melody",
                    prob: float = 0.9, num_draws: int = 200):
    """Posterior mean and central ``prob`` band of one feature group for each style, one panel per style."""
    import matplotlib.pyplot as plt

    from .models.posterior import POINT_COORDS, predict_contours

    styles = list(styles or post.styles)
    ncol = min(4, len(styles))
    nrow = int(np.ceil(len(styles) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.8 * nrow), sharex=True, sharey=True, squeeze=False)
    lo_q, hi_q = (1 - prob) / 2, (1 + prob) / 2
    for i, (ax, s) in enumerate(zip(axes.flat, styles)):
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


def variants_figure(model, inp, rendered, *, style: str | None, actor: str | None, seed: int, band_draws: int = 200,
                    intensity: float = 1.0, blend=None):
    """Variants' f0 over the posterior band and the neutral contour (stylised points and tracks).

    ``intensity`` and ``blend`` (take model only) are those of the conversion
    (:func:`bayes_sfc.models.take_posterior.predict_take`): the band is the
    contour mean at that intensity / blend.
    """
    from .synthesis.control import mix_label
    import jax
    from matplotlib import colormaps
    from matplotlib.figure import Figure       # no pyplot: a third of a second less at a cold start

    from .features.acoustic import measure_pitch
    from .models.posterior import POINT_COORDS, predict_contours
    from .synthesis.psola import sound

    n = inp.utt.n_syllables
    x = (np.arange(n)[:, None] + np.asarray(POINT_COORDS)[None]).ravel()
    take = getattr(model, "take", None)
    if take is not None:       # the take model's contour mean given this neutral input
        from .models.take_posterior import predict_take
        from .synthesis.convert import neutral_take_input

        v = predict_take(take, neutral_take_input(inp, model), actor=actor, style=None if blend else style,
                         key=jax.random.PRNGKey(seed), kind="mean", num_draws=band_draws, intensity=intensity,
                         blend=blend)[:, :, :3]
        band_label = "90 % band of the take model's contour mean (no take effects)"
        line_label = "lines: variant targets, posterior-predictive takes"
    else:
        ds = predict_contours(model.generators, n, actor=actor, style=style, key=jax.random.PRNGKey(seed),
                              num_draws=band_draws)
        v = ds["melody"].values
        band_label = "90 % band of the mean contour (before GV and process draws)"
        line_label = "lines: targets after GV"
    v = v.reshape(v.shape[0], -1)
    lo, hi = np.quantile(v, [0.05, 0.95], axis=0)
    fig = Figure(figsize=(9, 6.5))
    a1, a2 = fig.subplots(2, 1)
    a1.fill_between(x, lo, hi, color="0.8", lw=0, label=band_label)
    a1.plot(x, inp.f0_st.ravel(), "k--", lw=1.2, label="neutral input")
    cmap = colormaps["tab10"]
    for j, (var, timing, meas, y) in enumerate(rendered):
        c = cmap(j % 10)
        a1.plot(x, var.contours["melody"].ravel(), "-", color=c, lw=1.2, label=f"variant {var.index} target")
        a1.plot(x, meas["f0_st"].ravel(), "o", color=c, ms=3)
        if "track" in meas:      # the voiced frames convert measured already (no second pitch pass)
            t_v, hz_v = meas["track"]
        else:
            tr = measure_pitch(sound(y, inp.sr), floor=inp.pitch_range[0], ceiling=inp.pitch_range[1])
            t_v, hz_v = tr.times[tr.voiced], tr.f0[tr.voiced]
        a2.plot(t_v, 12 * np.log2(np.maximum(hz_v, 1e-9) / inp.register_hz), ".", color=c, ms=2)
    # the input's voiced frames from its analysis (load_neutral's second pitch pass, same range)
    a2.plot(inp.pitch_t, 12 * np.log2(np.maximum(inp.pitch_hz, 1e-9) / inp.register_hz), ".", color="k", ms=2,
            label="neutral input")
    a1.set_xlabel("syllable (20/50/80 % of each nucleus)")
    a1.set_ylabel("f0 (st re input register)")
    title = mix_label(style, blend) + ("" if intensity == 1.0 else f", intensity {intensity:g}")
    a1.set_title(f"{title}: {len(rendered)} variants ({line_label}; dots: measured on the output)")
    a1.legend(fontsize=7, ncol=3)
    a1.grid(alpha=0.3)
    a2.set_xlabel("time (s)")
    a2.set_ylabel("f0 (st re input register)")
    a2.set_title("Praat pitch of the outputs (colours as above) and of the neutral input (black)")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    return fig
