"""fit_svi's options: a decaying step size, a likelihood-free model for the guide's set-up, given start values."""

from __future__ import annotations

import numpy as np
import pytest


def _model(y, likelihood=True):
    import numpyro
    import numpyro.distributions as dist

    mu = numpyro.sample("mu", dist.Normal(0.0, 3.0))
    sd = numpyro.sample("sd", dist.HalfNormal(1.0))
    w = numpyro.sample("w", dist.Beta(2.0, 2.0))
    if likelihood:
        numpyro.sample("y", dist.Normal(mu + w, sd), obs=y)


def _y():
    return np.random.default_rng(0).normal(1.5, 0.4, size=40).astype(np.float32)


def test_the_step_size_decays_from_lr_to_lr_end_and_stays_there():
    from bayes_sfc.inference.svi import _schedule

    assert _schedule(0.03, None, 100) == 0.03
    f = _schedule(0.03, 0.003, 100)
    assert float(f(0)) == pytest.approx(0.03)
    assert float(f(50)) == pytest.approx(0.03 * 0.1 ** 0.5, rel=1e-5)
    assert float(f(100)) == pytest.approx(0.003, rel=1e-5)
    assert float(f(400)) == pytest.approx(0.003, rel=1e-5)


def test_a_likelihood_free_prior_model_gives_the_same_fit():
    """The guide set up on the priors alone: the same initial state, so the same fit, to the byte."""
    from functools import partial

    import jax

    from bayes_sfc.inference.svi import fit_svi

    kw = {"y": _y()}
    a = fit_svi(_model, kw, key=jax.random.PRNGKey(3), steps=400, num_draws=20, guide="lowrank", lr=0.05, lr_end=0.005)
    b = fit_svi(_model, kw, key=jax.random.PRNGKey(3), steps=400, num_draws=20, guide="lowrank", lr=0.05, lr_end=0.005,
                prior_model=partial(_model, likelihood=False))
    assert sorted(a.draws) == sorted(b.draws) == ["mu", "sd", "w"]
    for k in a.draws:
        np.testing.assert_array_equal(a.draws[k], b.draws[k])
    np.testing.assert_array_equal(a.losses, b.losses)
    assert b.settings["lr_end"] == 0.005
    # and it fits: the posterior of mu + w is near the data mean
    assert abs(float(np.mean(b.draws["mu"] + b.draws["w"])) - float(np.mean(kw["y"]))) < 0.3


def test_given_start_values_are_where_the_guide_starts():
    import jax
    import jax.numpy as jnp

    from bayes_sfc.inference.svi import fit_svi

    # one step at a tiny step size: the guide's location is still its start
    r = fit_svi(_model, {"y": _y()}, key=jax.random.PRNGKey(0), steps=1, lr=1e-8, num_draws=2000, guide="normal",
                init_scale=1e-3, init_values={"w": jnp.asarray(0.9), "mu": jnp.asarray(-2.0)})
    assert float(np.median(r.draws["w"])) == pytest.approx(0.9, abs=1e-3)
    assert float(np.median(r.draws["mu"])) == pytest.approx(-2.0, abs=1e-3)
    assert r.settings["init_values"] == ["mu", "w"]
    # the site not given starts at its prior median (HalfNormal(1): 0.674), of 15 draws
    assert 0.2 < float(np.median(r.draws["sd"])) < 1.5


def test_a_compiled_loop_served_from_the_cache_gives_the_bytes_of_a_fresh_compile():
    """Data of one shape share the compiled step loop; the data are its arguments, not constants in it."""
    import jax

    from bayes_sfc.inference import svi

    opts = dict(steps=300, num_draws=20, guide="lowrank", lr=0.05, lr_end=0.005)
    other = {"y": _y()[::-1] * 2.0 - 1.0}
    svi.clear_compiled_loops()
    fresh = svi.fit_svi(_model, other, key=jax.random.PRNGKey(5), **opts)
    svi.clear_compiled_loops()
    svi.fit_svi(_model, {"y": _y()}, key=jax.random.PRNGKey(4), **opts)   # compiles the loop
    assert len(svi._COMPILED_LOOPS) == 1
    served = svi.fit_svi(_model, other, key=jax.random.PRNGKey(5), **opts)
    assert len(svi._COMPILED_LOOPS) == 1                                   # a hit: nothing compiled
    for k in fresh.draws:
        np.testing.assert_array_equal(fresh.draws[k], served.draws[k])
    np.testing.assert_array_equal(fresh.losses, served.losses)
    # the fit is of its own data (mean −1.0 + 2·1.5 = 2.0), not the first fit's (1.5)
    assert abs(float(np.mean(served.draws["mu"] + served.draws["w"])) - float(np.mean(other["y"]))) < 0.3
    # another shape or another schedule: another program
    svi.fit_svi(_model, {"y": _y()[:30]}, key=jax.random.PRNGKey(5), **opts)
    svi.fit_svi(_model, other, key=jax.random.PRNGKey(5), **{**opts, "lr_end": 0.01})
    assert len(svi._COMPILED_LOOPS) == 3


def test_the_loop_cache_key_holds_a_partial_models_arguments():
    from functools import partial

    from bayes_sfc.inference.svi import _model_key

    assert _model_key(partial(_model, likelihood=False)) == _model_key(partial(_model, likelihood=False))
    assert _model_key(partial(_model, likelihood=False)) != _model_key(partial(_model, likelihood=True))
    assert _model_key(_model) == _model


def test_a_prior_model_fit_served_from_the_cache_sets_nothing_up_again_and_gives_the_same_bytes():
    """With a likelihood-free prior model the guide and its compiled initialisation are kept too: a later fit
    of the same shapes traces neither model again, starts from its own key, and gives a fresh fit's bytes."""
    from functools import partial

    import jax

    from bayes_sfc.inference import svi

    traced = []

    def prior(y):
        traced.append(1)
        return _model(y, likelihood=False)

    opts = dict(steps=200, num_draws=20, guide="lowrank", lr=0.05, lr_end=0.005, prior_model=prior)
    other = {"y": _y()[::-1] * 2.0 - 1.0}
    svi.clear_compiled_loops()
    fresh = svi.fit_svi(_model, other, key=jax.random.PRNGKey(7), **opts)
    svi.clear_compiled_loops()
    svi.fit_svi(_model, {"y": _y()}, key=jax.random.PRNGKey(6), **opts)
    n = len(traced)
    served = svi.fit_svi(_model, other, key=jax.random.PRNGKey(7), **opts)
    assert len(traced) == n and len(svi._COMPILED_LOOPS) == 1              # nothing traced again
    for k in fresh.draws:
        np.testing.assert_array_equal(fresh.draws[k], served.draws[k])
    np.testing.assert_array_equal(fresh.losses, served.losses)
    assert abs(float(np.mean(served.draws["mu"] + served.draws["w"])) - float(np.mean(other["y"]))) < 0.3
    # other start values: another key, set up afresh
    svi.fit_svi(_model, other, key=jax.random.PRNGKey(7), **opts, init_values={"w": np.float32(0.7)})
    assert len(svi._COMPILED_LOOPS) == 2 and len(traced) > n


def _sum_model(y, likelihood=True):
    """y ~ N(a + b, 0.3): the data place a + b only, so a and b are anti-correlated a posteriori (about −0.95)."""
    import numpyro
    import numpyro.distributions as dist

    a = numpyro.sample("a", dist.Normal(0.0, 0.2))
    b = numpyro.sample("b", dist.Normal(0.0, 0.2))
    w = numpyro.sample("w_tail", dist.Normal(0.0, 1.0))
    if likelihood:
        numpyro.sample("y", dist.Normal(a + b + 0.1 * w, 0.3), obs=y)


def test_a_hybrid_guide_is_mean_field_where_named_and_low_rank_elsewhere():
    import jax
    from numpyro.infer.autoguide import AutoLowRankMultivariateNormal, AutoNormal

    from bayes_sfc.inference.svi import fit_svi, make_guide

    y = {"y": _y() * 0.2}
    opts = dict(steps=1000, num_draws=2000, lr=0.05, lr_end=0.005)
    hyb = fit_svi(_sum_model, y, key=jax.random.PRNGKey(2), guide=("hybrid", ("w_*",)), **opts)
    mf = fit_svi(_sum_model, y, key=jax.random.PRNGKey(2), guide="normal", **opts)
    corr = lambda d: float(np.corrcoef(d["a"], d["b"])[0, 1])        # noqa: E731
    assert corr(hyb.draws) < -0.5          # the low-rank part holds the correlation of a and b (exact: -0.95)
    assert abs(corr(mf.draws)) < 0.1       # a mean-field guide cannot
    # both place a + b where the data do
    assert abs(float(np.mean(hyb.draws["a"] + hyb.draws["b"])) - float(np.mean(y["y"]))) < 0.05
    from numpyro import handlers

    g = make_guide(_sum_model, ("hybrid", ("w_*",)), init_scale=0.05)
    handlers.seed(g, rng_seed=0)(**y)       # sets the parts up
    parts = {type(p): {k for k, v in p.prototype_trace.items() if v["type"] == "sample" and not v["is_observed"]}
             for p in g}
    assert parts == {AutoNormal: {"w_tail"}, AutoLowRankMultivariateNormal: {"a", "b"}}
    with pytest.raises(ValueError, match="unknown guide"):
        make_guide(_sum_model, "full", init_scale=0.05)


def test_psis_check_takes_log_ratios_and_reads_their_tail():
    """q = N(0, 1) against p = N(0, 1.5²): the ratios' tail has Pareto shape 1 − 1/1.5² ≈ 0.56; against a
    narrower p = N(0, 0.7²) the tail is light (k̂ well below 0.5).  A NaN ratio is refused."""
    from scipy.stats import norm

    from bayes_sfc.inference.diagnostics import PARETO_K_LIMIT, psis_check

    z = np.random.default_rng(0).normal(size=4000)
    wide = psis_check(norm.logpdf(z, 0.0, 1.5) - norm.logpdf(z))
    narrow = psis_check(norm.logpdf(z, 0.0, 0.7) - norm.logpdf(z))
    assert 0.4 < wide["k_hat"] < PARETO_K_LIMIT and narrow["k_hat"] < 0.3
    assert narrow["ess"] > wide["ess"] and wide["n"] == 4000
    with pytest.raises(ValueError, match="finite log ratios"):
        psis_check(np.array([0.0] * 20 + [np.nan]))


def _normal_model(y):
    import numpyro
    import numpyro.distributions as dist

    mu = numpyro.sample("mu", dist.Normal(0.0, 3.0))
    numpyro.sample("y", dist.Normal(mu, 0.4), obs=y)


def test_log_ratio_draws_check_the_guide_and_leave_the_fit_as_it_was():
    """A Gaussian posterior that a mean-field guide can hold exactly: its log importance ratios are nearly
    constant (k̂ small, ESS near the draws); asking for them changes no draw of the fit."""
    import jax

    from bayes_sfc.inference.diagnostics import psis_check
    from bayes_sfc.inference.svi import fit_svi

    kw = {"y": _y()}
    a = fit_svi(_normal_model, kw, key=jax.random.PRNGKey(2), steps=2000, num_draws=20, lr=0.05, lr_end=0.002)
    b = fit_svi(_normal_model, kw, key=jax.random.PRNGKey(2), steps=2000, num_draws=20, lr=0.05, lr_end=0.002,
                log_ratio_draws=500)
    assert a.log_ratios is None and b.log_ratios.shape == (500,)
    np.testing.assert_array_equal(a.draws["mu"], b.draws["mu"])
    chk = psis_check(b.log_ratios)
    assert chk["k_hat"] < 0.5 and chk["ess"] > 400
    assert np.std(b.log_ratios) < 0.5
