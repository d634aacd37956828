"""The take likelihood's closed-form Gram products against dense Cholesky factors of the take covariance."""

from __future__ import annotations

import numpy as np
import pytest


def _case(dg: int, phi: float, seed: int = 0, slope: bool = False):
    """Four takes of up to 7 syllables: a fully unvoiced first syllable, an unvoiced run inside, partly
    voiced syllables, Student-t weights, a shorter take and a padded one (no syllable); ``slope``: a
    take-level slope term too (``TakeConfig.take_slope``)."""
    from bayes_sfc.models.take import TakeCov

    rng = np.random.default_rng(seed)
    U, N = 4, 7
    row = np.zeros((U, N), bool)
    row[0], row[1, :5], row[2] = True, True, True
    m = np.repeat(row[..., None], dg, -1)
    if dg == 3:
        m[0, 0] = False                      # the chain starts at syllable 1
        m[0, 3, 1:] = False                  # partly voiced
        m[1, 1:3] = False                    # two unvoiced syllables inside
        m[2, 2, 0] = m[2, 3, 2] = False      # partly voiced, next to each other
        m[2, 6] = False                      # unvoiced at the end
    else:
        m[2, 4] = False
    A = rng.normal(size=(U, dg, dg))
    Ce = 0.2 * (A @ np.swapaxes(A, 1, 2) + dg * np.eye(dg))
    xc = np.where(m, rng.normal(size=(U, N, dg)), 0.0)
    sw = np.exp(0.4 * rng.normal(size=(U, N, 1))) * np.ones((1, 1, dg))
    cov = TakeCov(Ce=Ce, phi=np.float64(phi), off_sd=np.array([0.7, 0.3, 1.1, 0.5]),
                  rng_sd=np.array([0.4, 0.2, 0.0, 0.6]) if dg == 3 else np.zeros(U), xc=xc, m=m, sw=sw)
    if slope:
        pos = np.broadcast_to(np.where(row, (np.arange(N) + 0.5) / row.sum(1, keepdims=True) - 0.5, 0.0)[..., None],
                              (U, N, dg))
        cov = cov._replace(slp_sd=np.array([0.9, 0.5, 0.3, 0.0]), pos=pos)
    design = np.where(m[..., None], rng.normal(size=(U, N, dg, 3)), 0.0)
    extra = np.where(m[..., None], rng.normal(size=(U, N, dg, 1)), 0.0)
    return cov, design, extra, row


@pytest.mark.parametrize("dg,phi,slope", [(3, 0.8, False), (3, -0.4, False), (1, 0.6, False), (3, 0.8, True),
                                          (1, 0.6, True)])
def test_gram_and_log_det_equal_the_dense_cholesky(dg, phi, slope):
    """colsᵀ B⁻¹ cols and log det B, B the dense take covariance restricted to the observed values (f0
    points unvoiced at a take's start, inside and at its end, partly voiced syllables side by side)."""
    import jax
    import jax.numpy as jnp

    from bayes_sfc.models.take import JITTER, dense_cov
    from bayes_sfc.models.take_gram import chain_links, take_gram

    with jax.enable_x64(True):
        cov, design, extra, row = _case(dg, phi, slope=slope)
        U, N = row.shape
        G, ld = take_gram(cov._replace(phi=jnp.float64(phi)), jnp.asarray(design), jnp.asarray(extra),
                          tuple(jnp.asarray(x) for x in chain_links(cov.m, row)), jnp.asarray(row))
        B = np.asarray(dense_cov(cov, xp=np)) - JITTER * np.eye(N * dg) * cov.m.reshape(U, 1, -1)
        # the full design: output d's columns on its own values only, ordered (d, j)
        X = (design[..., None, :] * np.eye(dg)[:, :, None]).reshape(U, N * dg, dg * 3)
        cols = np.concatenate([X, extra.reshape(U, N * dg, 1)], -1)
        for u in range(U):
            o = cov.m[u].ravel()
            Bo = B[u][np.ix_(o, o)]
            want = cols[u, o].T @ np.linalg.solve(Bo, cols[u, o]) if o.any() else np.zeros((cols.shape[-1],) * 2)
            assert np.allclose(np.asarray(G[u]), want, rtol=1e-8, atol=1e-9), u
            assert np.isclose(float(ld[u]), np.linalg.slogdet(Bo)[1] if o.any() else 0.0, atol=1e-9), u


def test_chain_links_skip_unvoiced_syllables_and_list_the_partly_voiced_values():
    from bayes_sfc.models.take_gram import MISSING_PAD, chain_links

    cov, _, _, row = _case(3, 0.5)
    prev, nxt, miss = chain_links(cov.m, row)
    assert prev[0].tolist() == [-1, -1, 1, 2, 3, 4, 5] and nxt[0].tolist() == [-1, 2, 3, 4, 5, 6, -1]
    assert prev[1].tolist() == [-1, -1, -1, 0, 3, -1, -1]          # syllables 1, 2 unvoiced; 5, 6 not the take's
    assert sorted(miss[0][miss[0] != MISSING_PAD].tolist()) == [10, 11]
    assert sorted(miss[2][miss[2] != MISSING_PAD].tolist()) == [6, 11]
    assert np.all(miss[3] == MISSING_PAD) and np.all(prev[3] == -1)
