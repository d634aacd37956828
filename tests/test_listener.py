"""The automatic listener and the likelihood-ratio test."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.evaluation.listener import (LISTENER_FEATURES, likelihood_ratio_test, listen, scores, take_statistics,
                                           train_listener)

from simulated import simulated_featureset


def test_statistics_and_listener_separate_styles():
    fs = simulated_featureset(seed=0)
    X = take_statistics(fs)
    assert X.shape == (len(fs.utterances), len(LISTENER_FEATURES)) and np.isfinite(X).all()
    y = [u["style"] for u in fs.utterances]
    lst = train_listener(X, y)
    fresh = simulated_featureset(seed=5)
    ans = listen(lst, take_statistics(fresh))
    sc = scores([u["style"] for u in fresh.utterances], ans, lst.styles)
    assert sc["macro_f1"] > 0.9                       # styles shift f0 by several semitones
    assert np.array(sc["confusion"]).sum() == len(fresh.utterances)


def test_likelihood_ratio_test():
    same = likelihood_ratio_test([[8, 2], [1, 9]], [[16, 4], [2, 18]])
    assert same["G"] == pytest.approx(0.0, abs=1e-9) and same["p_value"] == pytest.approx(1.0)
    diff = likelihood_ratio_test([[10, 0], [0, 10]], [[0, 10], [10, 0]])
    assert diff["p_value"] < 1e-6 and diff["dof"] == 2
