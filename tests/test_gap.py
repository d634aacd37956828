"""Swapping groups of eGeMAPS functionals between real takes and their stimuli (evaluation/gap.py)."""

import numpy as np

from bayes_sfc.evaluation.egemaps_listener import egemaps_names, train_egemaps_listener
from bayes_sfc.evaluation.gap import FUNCTIONAL_GROUPS, functional_groups, swap_accuracies


def test_every_egemaps_functional_is_in_exactly_one_group():
    g = functional_groups()
    cols = sorted(j for v in g.values() for j in v)
    assert cols == list(range(len(egemaps_names()))) == list(range(88))
    assert list(g) == [name for name, _ in FUNCTIONAL_GROUPS]
    names = egemaps_names()
    assert names.index("loudnessPeaksPerSec") in g["temporal"]
    assert names.index("spectralFluxUV_sma3nz_amean") in g["tilt, unvoiced"]


def test_the_group_that_carries_the_styles_is_the_one_whose_swap_restores_them():
    """Styles are told apart by the F0 functionals alone; stimuli keep everything but scramble F0. Taking F0
    from the real takes gives the real accuracy back, taking any other group changes nothing, and real takes
    with the stimuli's F0 fall to the stimuli's accuracy."""
    rng = np.random.default_rng(0)
    names = list(egemaps_names())
    f0 = functional_groups(names)["F0"]
    styles, speakers, sentences = [], [], []
    for a in ("a", "b"):
        for j in range(8):
            for s in ("happy", "sad", "angry"):
                styles.append(s), speakers.append(a), sentences.append(f"s{j}")
    n = len(styles)
    X = rng.standard_normal((n, len(names)))
    shift = {"happy": 2.0, "sad": -2.0, "angry": 0.0}
    X[:, f0] += np.array([shift[s] for s in styles])[:, None] * np.linspace(1.0, 0.5, len(f0))[None]
    train = [i for i, s in enumerate(sentences) if s not in ("s6", "s7")]
    lis = train_egemaps_listener(X[train], [styles[i] for i in train], speakers=[speakers[i] for i in train],
                                 sentences=[sentences[i] for i in train], seed=0)
    test = [i for i in range(n) if i not in train]
    Xr = X[test]
    Xs = Xr.copy()
    Xs[:, f0] = rng.standard_normal((len(test), len(f0)))
    kw = dict(truth=[styles[i] for i in test], speakers=[speakers[i] for i in test], listeners=[lis] * len(test))
    r = swap_accuracies(Xr, Xs, names=names, top=3, **kw)
    assert r["real_accuracy"] > 0.8 and r["stimulus_accuracy"] < 0.6
    assert r["groups"]["F0"]["stimulus_with_real"] == r["real_accuracy"]
    assert r["groups"]["F0"]["real_with_stimulus"] == r["stimulus_accuracy"]
    for g, v in r["groups"].items():
        if g != "F0":
            assert v["stimulus_with_real"] == r["stimulus_accuracy"] and v["real_with_stimulus"] == r["real_accuracy"]
    assert r["single"][0]["functional"].startswith("F0semitone") and len(r["single"]) == 3
