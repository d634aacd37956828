"""The listener gap (evaluation/listener_gap.py) and the line bootstrap of the accuracy ratio, on toy statistics."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.evaluation.listener import accuracy_ratio_bootstrap, lr_test_bootstrap, train_listener
from bayes_sfc.evaluation.listener_gap import gap_counts, pool_gaps


@pytest.fixture(scope="module")
def toy():
    """Two styles told apart by statistic 0 only; statistic 1 is noise; the stimuli of "a" sit at "b"'s level."""
    rng = np.random.default_rng(0)
    Xt = np.column_stack([np.r_[rng.normal(0, 0.3, 40), rng.normal(3, 0.3, 40)], rng.normal(0, 1, 80)])
    yt = ["a"] * 40 + ["b"] * 40
    lis = train_listener(Xt, yt)
    X = np.column_stack([np.r_[rng.normal(3, 0.3, 10), rng.normal(3, 0.3, 10)], rng.normal(0, 1, 20)])
    return lis, Xt, yt, X, ["a"] * 10 + ["b"] * 10


def test_the_statistic_that_carries_the_gap_is_found(toy):
    lis, Xt, yt, X, st = toy
    g = gap_counts(lis, X, st, Xt, yt, names=("level", "noise"))
    assert g["correct"] == 10                      # every "b" right, every "a" heard as "b"
    assert g["corrected"]["level"] == 20 and g["all_corrected"] == 20
    assert g["corrected"]["noise"] <= 11           # moving the noise statistic changes (almost) nothing
    # the "a" stimuli sit some 3 / 0.3 = 10 training sds above the "a" takes on the level statistic
    expected = (X[:10, 0].mean() - Xt[:40, 0].mean()) / Xt[:40, 0].std()
    assert g["bias_sum"]["a"][0] / g["n_style"]["a"] == pytest.approx(expected) and expected > 5
    assert abs(g["bias_sum"]["b"][0] / g["n_style"]["b"]) < 2


def test_runs_pool_by_counts(toy):
    lis, Xt, yt, X, st = toy
    g1 = gap_counts(lis, X, st, Xt, yt, names=("level", "noise"))
    g2 = gap_counts(lis, X[10:], st[10:], Xt, yt, names=("level", "noise"))      # a run with only "b"
    p = pool_gaps([g1, g2, {}])
    assert p["n"] == 30 and p["accuracy"] == pytest.approx(20 / 30)
    assert p["corrected"]["level"] == pytest.approx(30 / 30) and p["n_style"] == {"a": 10, "b": 20}
    assert p["bias"]["a"][0] == pytest.approx(g1["bias_sum"]["a"][0] / 10)
    assert pool_gaps([]) == {}


def test_a_statistic_constant_within_a_style_has_no_bias_but_is_still_corrected(toy):
    lis, Xt, yt, X, st = toy
    Xt2, X2 = Xt.copy(), X.copy()
    Xt2[:40, 1] = 0.0                              # statistic 1 constant in the "a" training takes
    g = gap_counts(train_listener(Xt2, yt), X2, st, Xt2, yt, names=("level", "noise"))
    assert np.isnan(g["bias_sum"]["a"][1]) and np.isfinite(g["bias_sum"]["a"][0])
    with pytest.raises(ValueError, match="columns"):
        gap_counts(lis, X[:, :1], st, Xt, yt, names=("level", "noise"))


def test_the_accuracy_ratio_interval_resamples_lines():
    lines = [f"l{i // 4}" for i in range(40)]
    truth = ["a", "b"] * 20
    right = list(truth)
    half = [t if i < 20 else ("b" if t == "a" else "a") for i, t in enumerate(truth)]     # lines 0-4 right, 5-9 wrong
    same = accuracy_ratio_bootstrap(truth, right, lines, truth, right, lines, seed=1, n_boot=200)
    assert same["ratio_interval"] == [1.0, 1.0] and same["share_at_least"] == 1.0 and same["n_lines"] == 10
    r = accuracy_ratio_bootstrap(truth, half, lines, truth, right, lines, seed=1, n_boot=400)
    lo, hi = r["ratio_interval"]
    assert lo < 0.5 < hi and hi - lo > 0.2         # whole lines right or wrong: a wide interval
    assert r == accuracy_ratio_bootstrap(truth, half, lines, truth, right, lines, seed=1, n_boot=400)
    assert accuracy_ratio_bootstrap(truth, half, lines, truth, ["c"] * 40, lines, n_boot=50) == {"n_boot": 0}


def test_the_lr_bootstrap_draws_the_same_lines_as_before():
    # the shared line resampler keeps lr_test_bootstrap's random stream: the same lines for the same seed
    lines = [f"l{i // 3}" for i in range(30)]
    truth = ["a", "b", "c"] * 10
    ans = ["a", "a", "c"] * 10
    r = lr_test_bootstrap(truth, ans, lines, truth, truth, lines, ["a", "b", "c"], seed=3, n_boot=100)
    assert r["n_boot"] == 100 and r["n_lines"] == 10 and r["G_interval"][0] <= r["G_interval"][1]
    assert r == lr_test_bootstrap(truth, ans, lines, truth, truth, lines, ["a", "b", "c"], seed=3, n_boot=100)
