"""Process draws of the variants: a whole-take offset plus syllable deviations, nuclei kept whole."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.synthesis.variants import process_draw


def _key(i):
    import jax

    return jax.random.PRNGKey(i)


def test_variance_and_split():
    sd = np.array([2.0])
    draws = np.stack([process_draw(sd, 6, key=_key(i), offset_share=0.5) for i in range(2000)])   # (R, n, 1)
    assert draws.var() == pytest.approx(4.0, rel=0.08)
    # the covariance of two syllables of one take is the offset's share of the variance
    cov = np.cov(draws[:, 0, 0], draws[:, 3, 0])[0, 1]
    assert cov == pytest.approx(2.0, abs=0.35)


def test_offset_only_and_syllables_only():
    sd = np.array([1.0])
    off = process_draw(sd, 5, key=_key(1), offset_share=1.0)
    assert np.allclose(off, off[0])                       # one value for the whole take
    syl = np.stack([process_draw(sd, 5, key=_key(i), offset_share=0.0) for i in range(1500)])
    c = np.corrcoef(syl[:, 0, 0], syl[:, 1, 0])[0, 1]
    assert abs(c) < 0.1                                   # independent syllables


def test_nucleus_points_move_together():
    sd = np.array([1.0, 2.0, 3.0])                        # one f0 channel, three stylisation points
    d = process_draw(sd, 4, key=_key(3), points=3)
    assert d.shape == (4, 3)
    assert np.allclose(d[:, 1], 2 * d[:, 0]) and np.allclose(d[:, 2], 3 * d[:, 0])


def test_same_key_same_draw():
    sd = np.array([1.5])
    assert np.array_equal(process_draw(sd, 7, key=_key(5)), process_draw(sd, 7, key=_key(5)))
    assert not np.array_equal(process_draw(sd, 7, key=_key(5)), process_draw(sd, 7, key=_key(6)))


def test_take_to_take_sd_recovers_the_simulated_noise():
    from bayes_sfc.models.process import take_to_take_sd

    from simulated import simulated_featureset

    fs = simulated_featureset(seed=1, takes=3, noise=0.4)
    r = take_to_take_sd(fs)
    assert r["n_pairs"] == 2 * 3 * 8 * 3                      # actors x styles x lengths x pairs of 3 takes
    assert all(x == pytest.approx(0.4, rel=0.12) for x in r["sd"]["melody"])
    assert r["sd"]["rhythm"][0] == pytest.approx(0.05, rel=0.12)
    assert r["sd"]["energy"][0] == pytest.approx(0.4, rel=0.12)
    # one take per line: nothing to measure, and it says so
    assert take_to_take_sd(simulated_featureset(seed=1))["sd"] is None


def test_variants_use_the_smaller_of_sigma_and_take_to_take_sd():
    import warnings

    from bayes_sfc.inference.fit import fit_model
    from bayes_sfc.synthesis.variants import sample_variants

    from simulated import simulated_featureset

    fs = simulated_featureset(seed=2, takes=2, noise=0.3, lengths=(3, 5, 7))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = fit_model(fs, seed=0, steps=200, num_draws=20, gv=False, baseline=False, inputs="ramps")
    assert model.meta["process"]["sd"]["melody"][0] == pytest.approx(0.3, rel=0.3)
    a = sample_variants(model, 5, style="happy", n_variants=40, seed=0, process=True)
    b = sample_variants(model, 5, style="happy", n_variants=40, seed=0, process=False)
    d = np.stack([x.contours["energy"] - y.contours["energy"] for x, y in zip(a, b)])
    assert d.std() == pytest.approx(model.meta["process"]["sd"]["energy"][0], rel=0.35)
    model.meta["process"]["sd"]["energy"] = [0.0]             # a measured take-to-take sd of 0: no draw
    c = sample_variants(model, 5, style="happy", n_variants=2, seed=0, process=True)
    assert np.allclose(c[0].contours["energy"], b[0].contours["energy"])
