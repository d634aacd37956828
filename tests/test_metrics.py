import numpy as np
import pytest

from bayes_sfc.evaluation.metrics import crps_gaussian, crps_samples, interval_coverage, pit_values, rmse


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
