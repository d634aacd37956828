"""GV posterior: utterance variances, NUTS recovery on simulated data, target draws, equalisation, store."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_sfc.jaxconfig import configure

configure()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from bayes_sfc.models.data import GeneratorData, GroupSpec, Scaler  # noqa: E402
from bayes_sfc.models.gv import (  # noqa: E402
    fit_gv,
    group_index,
    gv_equalise,
    gv_from_arrays,
    gv_to_arrays,
    sample_target_variance,
    sample_target_variances,
    utterance_variances,
)

# simulated truth: 2 actors x 2 styles, mean log variance per (actor, style)
STYLE_MU = np.array([0.5, 2.0])
ACTOR_OFF = np.array([-0.4, 0.4])
OMEGA = 0.25
N_UTT = 14          # utterances per group
N_SYL = 9


def _exact_var(rng, n, var):
    """n values whose population variance is exactly ``var`` (mean arbitrary)."""
    x = rng.standard_normal(n)
    x = (x - x.mean()) / x.std()
    return 3.0 + x * np.sqrt(var)


def simulated_data(seed: int = 0):
    """GeneratorData with one feature group (D=2: output 0 real, output 1 padded) and known logv."""
    rng = np.random.default_rng(seed)
    keys = [(a, s) for a in range(2) for s in range(2)]
    K, N = len(keys), N_UTT * N_SYL
    Y = np.zeros((K, N, 1, 2))
    M = np.zeros((K, N, 1, 2), bool)
    row_utt = np.full((K, N), -1, np.int32)
    true_mu = np.array([STYLE_MU[s] + ACTOR_OFF[a] for a, s in keys])
    true_logv = []
    u = 0
    for k in range(K):
        for j in range(N_UTT):
            lv = true_mu[k] + OMEGA * rng.standard_normal()
            true_logv.append(lv)
            sl = slice(j * N_SYL, (j + 1) * N_SYL)
            Y[k, sl, 0, 0] = _exact_var(rng, N_SYL, np.exp(lv))
            M[k, sl, 0, 0] = True
            row_utt[k, sl] = u
            u += 1
    # an utterance with 2 observed syllables only: its variance is missing
    M[0, 2:N_SYL, 0, 0] = False
    data = GeneratorData(X=np.zeros((K, N, 3)), Y=Y, M=M, row_utt=row_utt,
                         actor_idx=np.array([a for a, _ in keys], np.int32),
                         style_idx=np.array([s for _, s in keys], np.int32),
                         out_mask=np.array([[True, False]]), actors=("A", "B"), styles=("calm", "lively"),
                         groups=(GroupSpec("melody", "f0", 1),),
                         scaler=Scaler(mean=np.zeros((1, 2)), sd=np.ones((1, 2))))
    return data, true_mu, np.array(true_logv)


@pytest.fixture(scope="module")
def sim():
    data, true_mu, true_logv = simulated_data()
    fit = fit_gv(data, key=jax.random.PRNGKey(1), num_warmup=300, num_samples=300)
    return data, true_mu, true_logv, fit


def test_utterance_variances_raw_units_and_mask():
    data, _, true_logv = simulated_data()
    # standardise with a non-trivial scaler: variances must come back in raw units
    sc = Scaler(mean=np.array([[1.5, 0.0]]), sd=np.array([[2.0, 1.0]]))
    data = data._replace(Y=np.where(data.M, sc.forward(data.Y), 0.0), scaler=sc)
    gd = utterance_variances(data)
    assert gd.logv.shape == (4 * N_UTT, 1, 2)
    assert not gd.mask[:, 0, 1].any()                      # padded output
    assert not gd.mask[0, 0, 0] and gd.mask[1:, 0, 0].all()  # < 3 observed syllables
    np.testing.assert_allclose(gd.logv[1:, 0, 0], true_logv[1:], atol=1e-9)
    assert list(gd.group[:N_UTT]) == [0] * N_UTT and gd.style[-1] == 1


def test_posterior_recovers_group_means(sim):
    data, true_mu, _, fit = sim
    post = fit.posterior
    assert post.mu.shape == (600, 4, 1, 2) and post.omega.shape == (600, 2, 1, 2)
    m, s = post.mu[:, :, 0, 0].mean(0), post.mu[:, :, 0, 0].std(0)
    assert np.all(np.abs(m - true_mu) < 3.5 * s + 0.05), (m, s, true_mu)
    assert np.all(s < 0.3)
    assert np.abs(np.median(post.omega[:, :, 0, 0]) - OMEGA).max() < 0.15
    assert fit.rhat_mu_max < 1.05 and np.isnan(fit.rhat_mu[:, 0, 1]).all()
    assert fit.divergences < 30
    assert post.keys == [("A", "calm"), ("A", "lively"), ("B", "calm"), ("B", "lively")]


def test_sample_target_variance_reproducible_and_masked(sim):
    post = sim[3].posterior
    a = sample_target_variance(post, style_index=1, group_index=1, key=jax.random.PRNGKey(5))
    b = sample_target_variance(post, style_index=1, group_index=1, key=jax.random.PRNGKey(5))
    c = sample_target_variance(post, style_index=1, group_index=1, key=jax.random.PRNGKey(6))
    assert a.shape == (1, 2) and a.tobytes() == b.tobytes()
    assert a[0, 0] != c[0, 0] and a[0, 0] > 0 and np.isnan(a[0, 1])
    many = sample_target_variances(post, 3, style_index=1, group_index=1, key=jax.random.PRNGKey(5))
    k1 = jax.random.split(jax.random.PRNGKey(5), 3)[1]
    np.testing.assert_array_equal(many[1], sample_target_variance(post, style_index=1, group_index=1, key=k1))
    with pytest.raises(ValueError):
        sample_target_variance(post, style_index=0, group_index=1, key=jax.random.PRNGKey(0))


def test_new_actor_draws_are_wider(sim):
    _, true_mu, _, fit = sim
    post = fit.posterior
    key = jax.random.PRNGKey(3)
    known = np.log(sample_target_variances(post, 3000, style_index=1, group_index=group_index(post, "B", "lively"),
                                           key=key)[:, 0, 0])
    new = np.log(sample_target_variances(post, 3000, style_index=1, group_index=None, key=key)[:, 0, 0])
    assert abs(known.mean() - true_mu[3]) < 0.3
    assert new.std() > 1.3 * known.std()
    assert group_index(post, "C", "lively") is None


def test_gv_equalise_exact_target_numpy_and_jax():
    rng = np.random.default_rng(0)
    c = rng.standard_normal((8, 3)) * [1.0, 3.0, 0.5] + [2.0, -1.0, 0.0]
    c[:, 2] = 4.0                                           # constant column: unchanged
    v = np.array([4.0, 0.25, 9.0])
    out = gv_equalise(c, v)
    assert isinstance(out, np.ndarray)
    np.testing.assert_allclose(out[:, :2].var(0), v[:2], rtol=1e-12)
    np.testing.assert_allclose(out.mean(0), c.mean(0), rtol=1e-12)
    np.testing.assert_array_equal(out[:, 2], c[:, 2])
    one = c[:1]
    np.testing.assert_array_equal(gv_equalise(one, v), one)
    out_j = gv_equalise(jnp.asarray(c, jnp.float32), jnp.asarray(v, jnp.float32))
    assert isinstance(out_j, jax.Array)
    np.testing.assert_allclose(np.asarray(out_j)[:, :2].var(0), v[:2], rtol=1e-4)
    jit_out = jax.jit(gv_equalise)(jnp.asarray(c, jnp.float32), jnp.asarray(v, jnp.float32))
    np.testing.assert_allclose(np.asarray(jit_out), np.asarray(out_j), rtol=1e-6)


def test_gv_equalise_mask_and_nan_target():
    c = np.array([[0.0, 1.0], [2.0, 5.0], [4.0, np.nan], [100.0, 3.0]])
    m = np.array([[True, True], [True, True], [True, False], [False, True]])
    out = gv_equalise(c, np.array([1.0, np.nan]), mask=m)
    np.testing.assert_allclose(out[:3, 0].var(), 1.0)        # statistics over observed rows only
    np.testing.assert_array_equal(out[:, 1], c[:, 1])         # NaN target: unchanged
    assert np.isfinite(out[3, 0])


def test_gv_arrays_round_trip(sim, tmp_path):
    post = sim[3].posterior
    arrs = gv_to_arrays(post)
    np.savez(tmp_path / "gv.npz", **arrs)
    with np.load(tmp_path / "gv.npz", allow_pickle=False) as z:
        back = gv_from_arrays(z)
    for f in post._fields:
        np.testing.assert_array_equal(getattr(back, f), getattr(post, f))
    assert back.keys == post.keys
    bad = dict(arrs)
    del bad["gv_omega"]
    with pytest.raises(KeyError, match="omega"):
        gv_from_arrays(bad)


def test_gv_per_channel_keeps_the_shape_inside_a_nucleus():
    from bayes_sfc.models.gv import MAX_GV_SCALE, gv_equalise_channels

    rng = np.random.default_rng(0)
    c = rng.normal(size=(10, 3)) * 0.3 + np.linspace(0, 1, 10)[:, None]
    target = c.var(0) * 4.0                               # ask for twice the sd
    out = gv_equalise_channels(c, target, points=3)
    dev_in, dev_out = c - c.mean(0), out - out.mean(0)
    np.testing.assert_allclose(dev_out, 2.0 * dev_in)     # one factor for the three points
    np.testing.assert_allclose(out.var(0).sum(), target.sum())
    big = gv_equalise_channels(c, c.var(0) * 100.0, points=3)
    np.testing.assert_allclose(big - big.mean(0), MAX_GV_SCALE * dev_in)   # capped
    assert np.array_equal(gv_equalise_channels(c[:1], target, points=3), c[:1])
