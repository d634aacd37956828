"""SVI skips a step whose loss or new parameters are not finite, and says how many it skipped."""

from __future__ import annotations

import numpy as np


def _model(threshold):
    import jax.numpy as jnp
    import numpyro
    import numpyro.distributions as dist

    x = numpyro.sample("x", dist.Normal(0.0, 1.0))
    # a region of NaN likelihood that guide draws sometimes reach
    numpyro.factor("f", jnp.where(x > threshold, jnp.nan, -0.5 * (x - 0.3) ** 2 / 0.01))


def test_non_finite_steps_are_skipped_and_counted():
    import jax

    from bayes_sfc.inference.svi import fit_svi

    res = fit_svi(_model, {"threshold": 0.5}, key=jax.random.PRNGKey(0), steps=400, num_draws=50, guide="normal",
                  init_scale=0.5)
    assert res.settings["skipped_steps"] > 0
    assert int(np.sum(~np.isfinite(res.losses))) == res.settings["skipped_steps"]
    assert all(np.all(np.isfinite(v)) for v in res.draws.values())
    # nothing to skip: the guard is SVI's update exactly
    clean = fit_svi(_model, {"threshold": 1e9}, key=jax.random.PRNGKey(0), steps=200, num_draws=10, guide="normal")
    assert clean.settings["skipped_steps"] == 0 and np.all(np.isfinite(clean.losses))
