"""A simulated feature set with known generator functions (for model tests)."""

from __future__ import annotations

import numpy as np

from bayes_sfc.features.featureset import FeatureSet
from bayes_sfc.features.ramps import ramps

STYLE_SHIFT = {"neutral": 0.0, "happy": 4.0, "sad": -3.0}
ACTOR_SHIFT = {"a": 0.0, "b": 0.5}


def true_f0(n: int, actor: str, style: str) -> np.ndarray:
    r = ramps(n)
    base = STYLE_SHIFT[style] + ACTOR_SHIFT[actor] - 2.0 * r[:, 2] * (1 if style != "sad" else -0.5)
    return np.repeat(base[:, None], 3, 1) + np.array([-0.3, 0.0, 0.3])


def true_C(n: int, actor: str, style: str) -> np.ndarray:
    r = ramps(n)
    return 0.1 * (style == "sad") + 0.5 * (r[:, 1] == 0)


def true_energy(n: int, actor: str, style: str) -> np.ndarray:
    return np.full(n, 2.0 * (style == "happy") - 1.0 * (style == "sad"))


def simulated_featureset(*, seed: int = 0, lengths=(3, 4, 5, 6, 7, 8, 9, 10), noise: float = 0.3,
                         actors=("a", "b"), styles=tuple(STYLE_SHIFT), takes: int = 1) -> FeatureSet:
    rng = np.random.default_rng(seed)
    cols = {k: [] for k in ("utt", "syl", "ramps", "f0", "f0_mask", "C", "energy", "energy_db", "expected",
                            "duration", "pause_after", "nucleus", "bounds")}
    utts = []
    for a in actors:
        for s in styles:
            for n, take in ((n, t) for n in lengths for t in range(1, takes + 1)):
                k = len(utts)
                f0 = true_f0(n, a, s) + noise * rng.standard_normal((n, 3))
                mask = rng.random((n, 3)) > 0.05
                f0 = np.where(mask, f0, np.nan)
                C = true_C(n, a, s) + 0.05 * rng.standard_normal(n)
                e = true_energy(n, a, s) + noise * rng.standard_normal(n)
                cols["utt"].append(np.full(n, k, np.int32))
                cols["syl"].append(np.arange(n, dtype=np.int32))
                cols["ramps"].append(ramps(n))
                cols["f0"].append(f0)
                cols["f0_mask"].append(mask)
                cols["C"].append(C)
                cols["energy"].append(e)
                cols["energy_db"].append(e - 20)
                cols["expected"].append(np.full(n, 0.2))
                cols["duration"].append(np.full(n, 0.2))
                cols["pause_after"].append(np.zeros(n))
                t = np.arange(n) * 0.2
                cols["nucleus"].append(np.stack([t + 0.05, t + 0.15], 1))
                cols["bounds"].append(np.stack([t, t + 0.2], 1))
                utts.append({"id": f"{a}_{s}_{n}" + (f"_{take}" if takes > 1 else ""), "actor": a, "style": s,
                             "sentence": f"s{n}", "take": str(take),
                             "n_syllables": n, "audio": "", "alignment": None, "motion": None})
    arrays = {k: np.concatenate(v) for k, v in cols.items()}
    return FeatureSet(arrays=arrays, utterances=utts,
                      meta={"corpus": "simulated", "neutral_style": "neutral",
                            "actors": {a: {"f0_ref_hz": 100.0} for a in actors}})
