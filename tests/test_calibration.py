import numpy as np

from bayes_sfc.evaluation.calibration import ranks_of_truth, uniformity_test


def test_calibrated_ranks_are_uniform_and_overconfident_ones_are_not():
    rng = np.random.default_rng(0)
    truth = rng.normal(size=3000)
    good = rng.normal(size=(99, 3000))
    r = ranks_of_truth(good, truth)
    assert r.min() >= 0 and r.max() <= 99
    assert uniformity_test(r, 99)["p_value"] > 0.01
    narrow = rng.normal(size=(99, 3000)) * 0.3
    u = uniformity_test(ranks_of_truth(narrow, truth), 99)
    assert u["p_value"] < 1e-6 and u["fraction_extreme"] > 0.3


def test_ties_are_split_reproducibly():
    d = np.zeros((9, 100))
    a = ranks_of_truth(d, np.zeros(100), seed=1)
    assert np.array_equal(a, ranks_of_truth(d, np.zeros(100), seed=1)) and len(set(a.tolist())) > 3
