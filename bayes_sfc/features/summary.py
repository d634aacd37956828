"""Plain-text and tabular summaries of a feature set (used by the CLI and reports)."""

from __future__ import annotations

import numpy as np

from .featureset import FeatureSet

__all__ = ["style_table", "summary_text"]


def style_table(fs: FeatureSet) -> list[dict]:
    """Per actor and style: takes, syllables, mean f0 (st), mean C, mean energy (dB re register).

    Means are over measured values only (masked f0 points are skipped).
    """
    rows = []
    actor = fs.column("actor")
    style = fs.column("style")
    f0 = fs.arrays["f0"]
    for a in fs.actors:
        for s in fs.styles:
            sel = (actor == a) & (style == s)
            if not sel.any():
                continue
            n_takes = len({int(u) for u in fs.arrays["utt"][sel]})
            rows.append({"actor": a, "style": s, "takes": n_takes, "syllables": int(sel.sum()),
                         "f0_st": float(np.nanmean(f0[sel])), "C": float(np.mean(fs.arrays["C"][sel])),
                         "energy_db": float(np.mean(fs.arrays["energy"][sel])),
                         "masked": float(1 - fs.arrays["f0_mask"][sel].mean())})
    return rows


def summary_text(fs: FeatureSet) -> str:
    lines = [f"corpus {fs.meta.get('corpus', '?')}: {len(fs.utterances)} takes, {len(fs)} syllables, "
             f"{len(fs.actors)} actors, {len(fs.styles)} styles; "
             f"{1 - fs.arrays['f0_mask'].mean():.1%} of f0 points masked (unvoiced nuclei)"]
    for a, m in fs.meta.get("actors", {}).items():
        lines.append(f"  actor {a}: register {m['f0_ref_hz']:.1f} Hz (from {m['register_from']}), "
                     f"pitch range {m['pitch_floor_hz']:.0f}-{m['pitch_ceiling_hz']:.0f} Hz")
    lines.append(f"  {'actor':<10} {'style':<14} {'takes':>5} {'syll':>5} {'f0 st':>7} {'C':>7} {'E dB':>7}")
    for r in style_table(fs):
        lines.append(f"  {r['actor']:<10} {r['style']:<14} {r['takes']:>5} {r['syllables']:>5} "
                     f"{r['f0_st']:>7.2f} {r['C']:>7.3f} {r['energy_db']:>7.2f}")
    return "\n".join(lines)
