import numpy as np
import pytest

from bayes_sfc.evaluation.metrics import (
    cluster_bootstrap_interval, crps_gaussian, crps_samples, interval_coverage, pit_values, rmse,
)


def test_rmse_respects_mask():
    assert rmse([1, 2, 100], [1, 2, 0], [True, True, False]) == 0.0
    assert np.isnan(rmse([1.0], [np.nan]))


def test_coverage_of_calibrated_gaussian():
    rng = np.random.default_rng(0)
    draws = rng.normal(size=(4000, 2000))
    truth = rng.normal(size=2000)
    assert interval_coverage(draws, truth, prob=0.9) == pytest.approx(0.9, abs=0.02)
    assert interval_coverage(draws, truth, prob=0.5) == pytest.approx(0.5, abs=0.03)
    assert interval_coverage(draws * 0.3, truth, prob=0.9) < 0.5   # overconfident


def test_crps_samples_matches_closed_form():
    rng = np.random.default_rng(1)
    truth = rng.normal(size=300)
    draws = rng.normal(size=(5000, 300)) * 1.5 + 0.2
    assert crps_samples(draws, truth) == pytest.approx(crps_gaussian(0.2, 1.5, truth), rel=0.02)


def test_pit_uniform_when_calibrated():
    rng = np.random.default_rng(2)
    p = pit_values(rng.normal(size=(2000, 3000)), rng.normal(size=3000))
    assert np.histogram(p, bins=5, range=(0, 1))[0].min() > 500


def test_the_cluster_bootstrap_resamples_whole_clusters():
    rng = np.random.default_rng(3)
    inside = rng.random(60) < 0.9
    # every take of a cluster shares its outcome: 12 clusters of 5 are 12 draws, not 60
    shared = np.repeat(rng.random(12) < 0.9, 5)
    lo_ind, hi_ind = cluster_bootstrap_interval(inside, np.arange(60), seed=0)
    lo_sh, hi_sh = cluster_bootstrap_interval(shared, np.repeat(np.arange(12), 5), seed=0)
    assert lo_ind <= inside.mean() <= hi_ind and lo_sh <= shared.mean() <= hi_sh
    assert hi_sh - lo_sh > 1.5 * (hi_ind - lo_ind) > 0
    # its binomial sd at n = 60 is 3.9 points: a 95 % interval about 15 points wide
    assert 0.08 < hi_ind - lo_ind < 0.22
    assert cluster_bootstrap_interval(inside, np.arange(60), seed=0) == [lo_ind, hi_ind]
    assert cluster_bootstrap_interval([1.0, 1.0], ["a", "b"], seed=0) == [1.0, 1.0]
    assert np.isnan(cluster_bootstrap_interval([], [], seed=0)).all()
