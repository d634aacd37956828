"""Bayesian generators on simulated data with known functions: fit, predict, store, errors."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from bayes_sfc.jaxconfig import configure

configure()
import jax  # noqa: E402

from bayes_sfc.errors import UnknownStyleError  # noqa: E402
from bayes_sfc.inference.fit import DiagnosticsWarning, fit_generators, fit_model  # noqa: E402
from bayes_sfc.models.data import build_data  # noqa: E402
from bayes_sfc.models.generators import GeneratorConfig  # noqa: E402
from bayes_sfc.models.posterior import predict_contours  # noqa: E402
from bayes_sfc.models.store import ModelStoreError, load_model, save_model  # noqa: E402

from simulated import simulated_featureset, true_C, true_f0  # noqa: E402


@pytest.fixture(scope="module")
def fs():
    return simulated_featureset()


@pytest.fixture(scope="module")
def model(fs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        return fit_model(fs, seed=0, steps=1500, num_draws=200, baseline_steps=800, inputs="ramps")


def test_layout_is_vectorised(fs):
    d = build_data(fs)
    assert d.X.shape[0] == 6 and d.Y.shape[2:] == (3, 3)
    assert d.M[..., 1, 1:].sum() == 0          # rhythm has one output: padding masked
    assert not d.M[d.row_utt < 0].any()        # padded rows masked


def test_posterior_mean_recovers_known_function(model):
    post = model.generators
    for actor, style in [("a", "happy"), ("b", "sad")]:
        ds = predict_contours(post, 7, actor=actor, style=style, key=jax.random.PRNGKey(1))
        mean = ds["melody"].mean("draw").values
        assert np.sqrt(np.mean((mean - true_f0(7, actor, style)) ** 2)) < 0.5
        c = ds["rhythm"].mean("draw").values
        assert np.sqrt(np.mean((c - true_C(7, actor, style)) ** 2)) < 0.15


def test_named_dimensions_and_unseen_lengths(model):
    ds = predict_contours(model.generators, 23, actor="a", style="neutral", key=jax.random.PRNGKey(0), num_draws=50)
    assert ds["melody"].dims == ("draw", "syllable", "point")
    assert ds["melody"].shape == (50, 23, 3) and ds["rhythm"].shape == (50, 23)
    assert np.isfinite(ds["melody"].values).all()
    # extrapolation is less certain than interpolation
    sd_far = ds["melody"].std("draw").values.mean()
    sd_in = predict_contours(model.generators, 6, actor="a", style="neutral", key=jax.random.PRNGKey(0),
                             num_draws=50)["melody"].std("draw").values.mean()
    assert sd_far > sd_in


def test_new_actor_is_wider_and_reproducible(model):
    post = model.generators
    k = jax.random.PRNGKey(3)
    known = predict_contours(post, 6, actor="a", style="happy", key=k)["melody"].std("draw").values.mean()
    new1 = predict_contours(post, 6, actor=None, style="happy", key=k)
    new2 = predict_contours(post, 6, actor=None, style="happy", key=k)
    assert new1["melody"].std("draw").values.mean() > known
    np.testing.assert_array_equal(new1["melody"].values, new2["melody"].values)
    other = predict_contours(post, 6, actor=None, style="happy", key=jax.random.PRNGKey(4))
    assert not np.array_equal(other["melody"].values, new1["melody"].values)


def test_unknown_style_lists_known(model):
    with pytest.raises(UnknownStyleError, match="known styles: neutral, happy, sad"):
        predict_contours(model.generators, 5, actor="a", style="angry", key=jax.random.PRNGKey(0))


def test_calibration_on_fresh_data(model):
    """90 % predictive intervals cover roughly 90 % of fresh simulated takes."""
    from bayes_sfc.models.posterior import predict_mean_std

    fresh = simulated_featureset(seed=99, lengths=(5, 8))
    inside = []
    for k, u in enumerate(fresh.utterances):
        mu, sig = predict_mean_std(model.generators, u["n_syllables"], u["actor"], u["style"],
                                   key=jax.random.PRNGKey(k), noise=True)
        sl = fresh.utterance_slice(k)
        lo, hi = np.quantile(mu[:, :, 0, :], [0.05, 0.95], axis=0)
        t = fresh.arrays["f0"][sl]
        m = fresh.arrays["f0_mask"][sl]
        inside.append(((t >= lo) & (t <= hi))[m])
    cov = np.concatenate(inside).mean()
    assert 0.75 < cov < 0.99


def test_gv_and_baseline_in_bundle(model):
    assert model.gv is not None and model.baseline is not None
    assert model.meta["gv"]["rhat_mu_max"] < 1.1


def test_store_round_trip(model, tmp_path):
    p = save_model(model, tmp_path / "m")
    m2 = load_model(p)
    for k, v in model.generators.draws.items():
        np.testing.assert_array_equal(m2.generators.draws[k], v)
    a = predict_contours(model.generators, 5, actor="a", style="sad", key=jax.random.PRNGKey(0))
    b = predict_contours(m2.generators, 5, actor="a", style="sad", key=jax.random.PRNGKey(0))
    np.testing.assert_array_equal(a["melody"].values, b["melody"].values)
    np.testing.assert_array_equal(m2.baseline.V, model.baseline.V)
    np.testing.assert_array_equal(m2.gv.mu, model.gv.mu)
    with pytest.raises(ModelStoreError, match="exists"):
        save_model(model, p)


def test_store_rejects_corrupt_and_foreign(model, tmp_path):
    p = save_model(model, tmp_path / "m")
    raw = bytearray((p / "generators.npz").read_bytes())
    raw[100] ^= 0xFF
    (p / "generators.npz").write_bytes(bytes(raw))
    with pytest.raises(ModelStoreError, match="checksum"):
        load_model(p)
    doc = json.loads((p / "model.json").read_text())
    doc["schema_version"] = 0
    (p / "model.json").write_text(json.dumps(doc))
    with pytest.raises(ModelStoreError, match="schema version"):
        load_model(p)
    (p / "model.json").write_text("{not json")
    with pytest.raises(ModelStoreError, match="corrupt manifest"):
        load_model(p)
    with pytest.raises(ModelStoreError, match="not found"):
        load_model(tmp_path / "nothing")


def test_independent_prior_cannot_predict_new_actor(fs):
    d = build_data(fs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        post, _ = fit_generators(d, key=jax.random.PRNGKey(0), steps=200, num_draws=20,
                                 config=GeneratorConfig(prior="independent"))
    assert predict_contours(post, 4, actor="a", style="sad", key=jax.random.PRNGKey(0))["melody"].shape == (20, 4, 3)
    with pytest.raises(UnknownStyleError, match="independent prior"):
        predict_contours(post, 4, actor=None, style="sad", key=jax.random.PRNGKey(0))


def test_nuts_reports_predictive_diagnostics(fs):
    d = build_data(fs)
    with pytest.warns(DiagnosticsWarning):
        post, tree = fit_generators(d, key=jax.random.PRNGKey(0), method="nuts", num_warmup=10, num_samples=10,
                                    max_tree_depth=3)
    diag = post.inference["diagnostics"]
    assert {"divergences", "predictive_rhat_max", "predictive_ess_bulk_min"} <= set(diag)
    assert "sample_stats" in tree.children and "posterior_predictive" in tree.children
    assert post.num_draws == 20


def test_svi_warns_when_not_converged(fs):
    d = build_data(fs)
    with pytest.warns(DiagnosticsWarning, match="not converged"):
        fit_generators(d, key=jax.random.PRNGKey(0), steps=200, num_draws=10)


def test_same_seed_same_draws(fs):
    d = build_data(fs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        a, _ = fit_generators(d, key=jax.random.PRNGKey(5), steps=200, num_draws=10)
        b, _ = fit_generators(d, key=jax.random.PRNGKey(5), steps=200, num_draws=10)
    np.testing.assert_array_equal(a.draws["z"], b.draws["z"])


def test_same_seed_same_model_bytes(fs, tmp_path):
    paths = []
    for i in range(2):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DiagnosticsWarning)
            m = fit_model(fs, seed=1, steps=200, num_draws=20, baseline_steps=100, inputs="ramps")
        paths.append(save_model(m, tmp_path / f"m{i}"))
    for f in sorted(p.name for p in paths[0].iterdir()):
        assert (paths[0] / f).read_bytes() == (paths[1] / f).read_bytes(), f


def test_model_records_its_training_sentences(model, tmp_path):
    m2 = load_model(save_model(model, tmp_path / "m"))
    assert m2.meta["training"]["sentences"] == sorted({f"s{n}" for n in (3, 4, 5, 6, 7, 8, 9, 10)})
    assert len(m2.meta["training"]["utterances"]) == 48
