"""Leave-sentences-out evaluation helpers on simulated data."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from bayes_sfc.jaxconfig import configure

configure()
import jax  # noqa: E402

from bayes_sfc.evaluation.heldout import predict_heldout, score, sentence_folds  # noqa: E402
from bayes_sfc.inference.fit import DiagnosticsWarning, fit_generators  # noqa: E402
from bayes_sfc.models.baseline import fit_baseline  # noqa: E402
from bayes_sfc.models.data import build_data  # noqa: E402

from simulated import simulated_featureset  # noqa: E402


def test_folds_partition_sentences():
    fs = simulated_featureset()
    folds = sentence_folds(fs, n_folds=3, seed=1)
    flat = [s for f in folds for s in f]
    assert sorted(flat) == sorted({u["sentence"] for u in fs.utterances}) and len(flat) == len(set(flat))
    assert sentence_folds(fs, n_folds=3, seed=1) == folds


def test_heldout_scores_never_use_test_sentences():
    fs = simulated_featureset(lengths=(3, 4, 5, 6, 7, 8))
    test = ["s4", "s7"]
    train = [k for k, u in enumerate(fs.utterances) if u["sentence"] not in test]
    tst = [k for k, u in enumerate(fs.utterances) if u["sentence"] in test and u["style"] != "neutral"]
    data = build_data(fs, utterances=train, actors=fs.actors, styles=fs.styles)
    assert set(data.row_utt[data.row_utt >= 0].ravel()) == set(train)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        post, _ = fit_generators(data, key=jax.random.PRNGKey(0), steps=1200, num_draws=100)
    base = fit_baseline(data, key=jax.random.PRNGKey(1), steps=800)
    pred = predict_heldout(fs, post, {"baseline": base}, tst, key=jax.random.PRNGKey(2), num_draws=100)
    sc = score([pred])
    assert set(sc) == {"melody", "rhythm", "energy"}
    m = sc["melody"]
    assert m["n_values"] > 0 and m["rmse_bayes"] < 1.0          # true noise sd 0.3, smooth truth
    assert m["rmse_copy_neutral"] > m["rmse_bayes"]              # styles shift f0 by several st
    assert 0.6 < m["coverage90"] <= 1.0 and m["coverage50"] < m["coverage90"]
    assert m["baseline"]["n_values"] == m["n_values"]
    assert np.isfinite(m["baseline"]["crps"])


def test_posterior_predictive_checks_leave_an_undefined_statistic_nan_without_a_warning():
    """A take whose draws have no voiced f0 gives NaN f0 statistics, not numpy's empty-slice warning."""
    from bayes_sfc.evaluation.take_eval import _raw, posterior_predictive_checks

    fs = simulated_featureset(seed=3)
    k = 1
    real = _raw(fs, k)
    unvoiced = real.copy()
    unvoiced[:, :3] = np.nan
    draws = {k: np.stack([unvoiced + 0.01 * i for i in range(6)])}
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        out = posterior_predictive_checks(fs, draws, [k], train=[], n_variants=3)
    assert np.isnan(out["f0_jump_rms"]["model"]) and np.isnan(out["f0_sd"]["model"])
    assert np.isfinite(out["f0_jump_rms"]["real"])
    assert out["energy_mean"]["model"] == pytest.approx(out["energy_mean"]["real"] + 0.025, abs=1e-9)


def test_tail_checks_flag_predictive_takes_wider_than_any_real_take():
    """Predictive takes shifted by 3× the real range stray beyond it; ones shifted by a tenth of it never do."""
    from bayes_sfc.evaluation.take_eval import _raw, posterior_predictive_checks, real_take_range

    fs = simulated_featureset(seed=4, takes=2)
    expressive = [k for k, u in enumerate(fs.utterances) if u["style"] != fs.neutral_style]
    train, test = expressive[::2], expressive[1::2]
    lim = real_take_range(fs, train)
    assert all(np.isfinite(v) and v > 0 for v in lim.values())
    rng = np.random.default_rng(0)

    def checks(spread):
        draws = {}
        for k in test:
            shift = spread * lim["f0_mean"] * rng.uniform(-1.0, 1.0, 200)
            d = np.repeat(_raw(fs, k)[None], 200, axis=0)
            d[:, :, :3] += shift[:, None, None]
            draws[k] = d
        return posterior_predictive_checks(fs, draws, test, train, n_variants=3)["tails"]["f0_mean"]

    wide, narrow = checks(3.0), checks(0.1)
    assert wide["limit"] == pytest.approx(lim["f0_mean"])
    assert wide["model_beyond"] > 0.5 and narrow["model_beyond"] == 0.0
    # uniform shifts on ±3 × the range: the 95th percentile of |shift| is 0.95 × 3 × the range
    assert wide["model_q95"] == pytest.approx(2.85 * lim["f0_mean"], rel=0.1)
    assert narrow["real_beyond"] == 0.0
    assert posterior_predictive_checks(fs, draws={k: np.repeat(_raw(fs, k)[None], 4, 0) for k in test}, keys=test,
                                       n_variants=3).get("tails") is None
