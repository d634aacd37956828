"""Figures of one held-out evaluation (:func:`bayes_sfc.evaluation.evaluate.summarise`'s metrics).

Used by ``bayes-sfc evaluate`` and the evaluation report (:mod:`bayes_sfc.reports.evaluation`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import save_figure
from .tables import VAR_UNITS

__all__ = ["figures", "calibration_figure", "confusion_figure", "variants_figure"]


def calibration_figure(metrics: dict):
    """Coverage curves (nominal vs empirical) and PIT histograms, one column per feature group."""
    # lazy: pyplot at call time, so that importing this module leaves matplotlib's backend unchosen
    import matplotlib.pyplot as plt

    cal = metrics["calibration"]
    groups = list(cal)
    fig, ax = plt.subplots(2, len(groups), figsize=(3.3 * len(groups), 5.6), squeeze=False)
    for j, g in enumerate(groups):
        c = cal[g]
        ax[0, j].plot([0, 1], [0, 1], color="0.6", lw=1, ls="--")
        ax[0, j].plot(c["levels"], c["coverage"], "o-", color="C0")
        ax[0, j].set(title=f"{g}: interval coverage", xlabel="nominal", ylabel="empirical", xlim=(0, 1), ylim=(0, 1))
        h = np.asarray(c["pit_hist"], float)
        ax[1, j].bar(np.arange(len(h)) / len(h), h, width=1 / len(h), align="edge", color="C1", edgecolor="w")
        ax[1, j].axhline(h.sum() / len(h), color="0.3", lw=1, ls="--")
        ax[1, j].set(title=f"{g}: PIT histogram", xlabel="PIT", ylabel="count", xlim=(0, 1))
    fig.tight_layout()
    return fig


def confusion_figure(metrics: dict):
    """The listener's confusion matrices (row-normalised shading, counts written) for each set of stimuli."""
    # lazy: pyplot at call time, so that importing this module leaves matplotlib's backend unchosen
    import matplotlib.pyplot as plt

    lis = metrics["listener"]
    sets = [s for s in ("real", "converted", "baseline") if s in lis]
    fig, ax = plt.subplots(1, len(sets), figsize=(3.6 * len(sets), 3.6), squeeze=False)
    for j, name in enumerate(sets):
        cm = np.asarray(lis[name]["confusion"], float)
        rows = cm.sum(1, keepdims=True)
        frac = np.divide(cm, rows, out=np.zeros_like(cm), where=rows > 0)
        ax[0, j].imshow(frac, vmin=0, vmax=1, cmap="Blues")
        labels = lis[name]["labels"]
        ax[0, j].set(xticks=range(len(labels)), yticks=range(len(labels)), xlabel="listener's answer",
                     title=f"{name} (macro-F1 {lis[name]['macro_f1']:.2f})")
        ax[0, j].set_xticklabels([s[:4] for s in labels], rotation=90)
        ax[0, j].set_yticklabels(labels if j == 0 else [s[:4] for s in labels])
        for (r, c), v in np.ndenumerate(cm):
            if v:
                ax[0, j].text(c, r, int(v), ha="center", va="center", fontsize=7,
                              color="w" if frac[r, c] > 0.5 else "k")
    fig.tight_layout()
    return fig


def variants_figure(metrics: dict):
    """Errors of copy-neutral, baseline and the N variants against real takes, and the spreads."""
    # lazy: pyplot at call time, so that importing this module leaves matplotlib's backend unchosen
    import matplotlib.pyplot as plt

    var = metrics["variants"]
    feats = [f for f in VAR_UNITS if f in var]
    fig, ax = plt.subplots(1, len(feats), figsize=(3.6 * len(feats), 3.4), squeeze=False)
    kinds = ("copy_neutral", "baseline", "mean_of_n", "of_mean", "best_of_n", "diversity", "real_spread")
    for j, f in enumerate(feats):
        vals = [var[f].get(k, float("nan")) for k in kinds]
        vals = [float("nan") if v is None else v for v in vals]
        ax[0, j].bar(range(len(kinds)), vals, color=["0.6", "C3", "C0", "C0", "C2", "C4", "C5"])
        ax[0, j].set_xticks(range(len(kinds)))
        ax[0, j].set_xticklabels(kinds, rotation=60, ha="right", fontsize=8)
        ax[0, j].set(title=f"{f} ({VAR_UNITS[f] or 'C'})")
    fig.suptitle("errors vs real held-out takes, and spreads (measured on audio)", fontsize=9)
    fig.tight_layout()
    return fig


def figures(metrics: dict, folder: Path, *, prefix: str = "") -> dict:
    """Save the calibration, confusion and variant figures of one evaluation; returns {kind: file name}."""
    folder = Path(folder)
    files = {}
    if metrics.get("calibration"):
        files["calibration"] = save_figure(calibration_figure(metrics), folder / f"{prefix}calibration.png").name
    if metrics.get("listener"):
        files["confusion"] = save_figure(confusion_figure(metrics), folder / f"{prefix}confusion.png").name
    if metrics.get("variants", {}).get("n_lines"):
        files["variants"] = save_figure(variants_figure(metrics), folder / f"{prefix}variants.png").name
    return files
