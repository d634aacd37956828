"""The take covariance's Gram products in closed form: ``colsᵀ B⁻¹ cols`` and ``log det B`` per take.

The take model integrates its output layer and take effects out, so its likelihood needs, for every take,
the products of its design and target columns under the inverse of the take's covariance

    B = S (R(φ) ⊗ Ce) S + σ_off² 1 1ᵀ + σ_rng² xc xcᵀ     (restricted to the observed entries)

(:class:`~bayes_sfc.models.take.TakeCov`).  Nothing here runs along the syllables one at a time:

* The residual is an AR(1) chain of ``Dg``-vectors, whose precision is known in closed form:
  ``(R ⊗ Ce)⁻¹ = Tᵀ (I ⊗ Ce⁻¹) T`` with ``T`` the AR(1) innovation transform
  (``(Ty)_0 = y_0``, ``(Ty)_t = (y_t − φ y_{t−1}) / √(1 − φ²)``), so ``yᵀ (R ⊗ Ce)⁻¹ y`` is a sum of
  shifted differences over all syllables at once.
* A syllable with no observed value (all three f0 points unvoiced) drops out of the chain exactly: its
  neighbours are ``gap`` syllables apart, with coefficient ``φ^gap`` (:func:`chain_links`).  The other
  unobserved values (one or two f0 points of a syllable) are marginalised exactly through the precision:
  for the observed block, ``A_oo⁻¹ = Q_oo − Q_om Q_mm⁻¹ Q_mo`` and ``det A_oo = det A · det Q_mm``.
  ``Q_mm`` is small (at most 6 values per take on EmoDB's melody) and its entries are products of the
  chain precision's three diagonals and ``Ce⁻¹``.
* The take effects (offset, range gain, and a slope where the layout has one) are a rank-2 (3) term, removed
  by the Woodbury identity.
* A Student-t residual's per-syllable sd ``S`` divides the observed columns first.

It replaced a Kalman filter (a ``lax.scan`` over syllables with one scalar update per observed value),
whose many small sequential steps, not arithmetic, set its cost on CPU.  The Gram is all the
likelihood needs (``WᵀW``, ``Wᵀz``, ``zᵀz`` of a whitened ``W``), and it is the same for every square
root of ``B⁻¹``.  ``tests/test_take_model.py`` checks value and gradient against the dense Cholesky
factors of :func:`~bayes_sfc.models.take.dense_cov`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["take_gram", "chain_links", "MISSING_PAD"]

#: the entry of ``miss`` that stands for no entry (each take's list is padded to the bucket's width)
MISSING_PAD = -1


def chain_links(M, row):
    """The residual chain's links and the values it marginalises, per take (numpy).

    ``M`` (U, N, Dg) bool: observed values; ``row`` (U, N) bool: the take's syllables.  A syllable with no
    observed value (all three f0 points unvoiced) drops out of the chain exactly: its neighbours are then
    ``gap`` syllables apart, AR coefficient ``φ^gap``.  Returns ``prev`` and ``next`` (U, N) int32, the
    previous and next kept syllable (−1: none, and at a syllable not kept), and ``miss`` (U, M) int32, the
    flat entries ``n·Dg + d`` of the unobserved values of kept syllables, padded with :data:`MISSING_PAD`.

    Examples
    --------
    >>> import numpy as np
    >>> M = np.array([[[1, 1, 1], [0, 0, 0], [1, 0, 1], [1, 1, 1]]], bool)   # syllable 1 unvoiced
    >>> prev, nxt, miss = chain_links(M, np.ones((1, 4), bool))
    >>> prev.tolist(), nxt.tolist(), miss.tolist()
    ([[-1, -1, 0, 2]], [[2, -1, 3, -1]], [[7]])
    """
    M = np.asarray(M, bool)
    kept = np.asarray(row, bool) & M.any(-1)
    U, N, Dg = M.shape
    prev = np.full((U, N), -1, np.int32)
    nxt = np.full((U, N), -1, np.int32)
    lists = []
    for u in range(U):
        t = np.flatnonzero(kept[u])
        prev[u, t[1:]] = t[:-1]
        nxt[u, t[:-1]] = t[1:]
        lists.append(np.flatnonzero((kept[u][:, None] & ~M[u]).ravel()))
    width = max([len(x) for x in lists], default=0)
    miss = np.full((U, width), MISSING_PAD, np.int32)
    for u, x in enumerate(lists):
        miss[u, :len(x)] = x
    return prev, nxt, miss


def _chain_precision(f, sd, nxt, t_i, t_j):
    """Entries ``(t_i, t_j)`` of the chain's inverse correlation ``Tᵀ T`` between kept syllables.

    ``f``, ``sd`` (U, N): each syllable's AR coefficient on the previous kept one and innovation sd
    (:func:`_steps`); ``nxt`` (U, N) int: the next kept syllable (−1: none); ``t_i`` (U, M, 1), ``t_j``
    (U, 1, M).  Diagonal ``1 / sd_t² + f_next² / sd_next²``; ``−f_t' / sd_t'²`` between ``t`` and its
    next kept syllable ``t'``; 0 elsewhere.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    U, M = t_i.shape[0], t_i.shape[1]
    at = lambda v, t: jnp.take_along_axis(v, t.reshape(U, -1), axis=1).reshape(t.shape)   # noqa: E731
    nx = at(nxt, t_i)
    has = nx >= 0
    fn, sn = at(f, jnp.maximum(nx, 0)), at(sd, jnp.maximum(nx, 0))
    diag = 1.0 / at(sd, t_i) ** 2 + jnp.where(has, fn ** 2 / sn ** 2, 0.0)
    f_j, s_j = at(f, t_j), at(sd, t_j)
    f_i, s_i = at(f, t_i), at(sd, t_i)
    nx_j = at(nxt, t_j)
    off = jnp.where(nx == t_j, -f_j / s_j ** 2, 0.0) + jnp.where(nx_j == t_i, -f_i / s_i ** 2, 0.0)
    return jnp.where(t_i == t_j, diag, off)


def _steps(phi, prev):
    """Each syllable's AR coefficient on the previous kept syllable, ``φ^gap`` (0 for a chain's first), and
    its innovation sd ``√(1 − φ^(2·gap))``: (U, N) each.  ``prev`` (U, N) int: the previous kept syllable
    (−1: none, or a syllable not kept)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    gap = jnp.where(prev >= 0, jnp.arange(prev.shape[1])[None] - prev, 0)
    p = phi[:, None]
    sign = jnp.where(gap % 2 == 0, 1.0, jnp.sign(p))
    f = jnp.where(gap > 0, sign * jnp.abs(p) ** gap, 0.0)
    return f, jnp.sqrt(1.0 - f ** 2)


def _small_cholesky(S):
    """Lower Cholesky factor and its inverse of a batch of 1 × 1, 2 × 2 or 3 × 3 SPD matrices (…, D, D).

    Written out (a handful of elementwise operations): LAPACK's batched factorisation and JAX's derivative
    of it are custom calls whose set-up costs more than the arithmetic of such small matrices.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    D = S.shape[-1]
    if D > 3:
        # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
        from jax.scipy.linalg import solve_triangular
        L = jnp.linalg.cholesky(S)
        return L, solve_triangular(L, jnp.broadcast_to(jnp.eye(D, dtype=S.dtype), S.shape), lower=True)
    zero = jnp.zeros_like(S[..., 0, 0])
    l11 = jnp.sqrt(S[..., 0, 0])
    if D == 1:
        return l11[..., None, None], (1.0 / l11)[..., None, None]
    l21 = S[..., 1, 0] / l11
    l22 = jnp.sqrt(S[..., 1, 1] - l21 ** 2)
    if D == 2:
        L = jnp.stack([jnp.stack([l11, zero], -1), jnp.stack([l21, l22], -1)], -2)
        i11, i22 = 1.0 / l11, 1.0 / l22
        Li = jnp.stack([jnp.stack([i11, zero], -1), jnp.stack([-l21 * i11 * i22, i22], -1)], -2)
        return L, Li
    l31 = S[..., 2, 0] / l11
    l32 = (S[..., 2, 1] - l31 * l21) / l22
    l33 = jnp.sqrt(S[..., 2, 2] - l31 ** 2 - l32 ** 2)
    L = jnp.stack([jnp.stack([l11, zero, zero], -1), jnp.stack([l21, l22, zero], -1),
                   jnp.stack([l31, l32, l33], -1)], -2)
    i11, i22, i33 = 1.0 / l11, 1.0 / l22, 1.0 / l33
    i21 = -l21 * i11 * i22
    i32 = -l32 * i22 * i33
    i31 = -(l31 * i11 + l32 * i21) * i33
    Li = jnp.stack([jnp.stack([i11, zero, zero], -1), jnp.stack([i21, i22, zero], -1),
                    jnp.stack([i31, i32, i33], -1)], -2)
    return L, Li


def _rows(Y, idx):
    """``Y[u, idx[u, t]]`` along axis 1, 0 where ``idx`` is negative."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    e = (None,) * (Y.ndim - 2)
    return jnp.where((idx >= 0)[(...,) + e], jnp.take_along_axis(Y, jnp.maximum(idx, 0)[(...,) + e], axis=1), 0.0)


def _innovations(Y, f, sd, prev, kept):
    """``T y`` along the kept syllables (axis 1): ``(y_t − f_t y_prev(t)) / sd_t``, 0 at a syllable not kept."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    e = (None,) * (Y.ndim - 2)
    return jnp.where(kept[(...,) + e], (Y - f[(...,) + e] * _rows(Y, prev)) / sd[(...,) + e], 0.0)


def _adjoint_innovations(E, f, sd, nxt):
    """``Tᵀ e`` along the syllables (axis 1), for ``e`` 0 at a syllable not kept:
    ``e_t / sd_t − (f_t' / sd_t') e_t'`` with ``t'`` the next kept syllable."""
    e = (None,) * (E.ndim - 2)
    return E / sd[(...,) + e] - _rows(E * (f / sd)[(...,) + e], nxt)


def _unvoiced_correction(G, ld, inn_d, xi_e, Cei, f, sd, nxt, miss):
    """The Gram and log det of :func:`take_gram` with the unvoiced values of kept syllables marginalised.

    ``Yᵀ (Q_oo − Q_om Q_mm⁻¹ Q_mo) Y`` with ``Q_mo Y`` read off ``Q Ȳ = Tᵀ (I ⊗ Ce⁻¹) T Ȳ`` at the listed
    entries, and ``det A_oo = det A · det Q_mm``.  ``inn_d`` (U, N, Dg, k) and ``xi_e`` (U, N, Dg, c) are
    the design's innovations and the extra columns' innovations times ``Ce⁻¹``.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp
    from jax.scipy.linalg import solve_triangular

    U, N, Dg, k = inn_d.shape
    c2 = xi_e.shape[-1]
    M = miss.shape[-1]
    ok = miss != MISSING_PAD
    at = jnp.where(ok, miss, 0)
    ti, di = at // Dg, at % Dg
    TT_d = _adjoint_innovations(inn_d, f, sd, nxt)                  # (U, N, Dg, k): per design column
    QY_e = _adjoint_innovations(xi_e, f, sd, nxt).reshape(U, N * Dg, c2)
    Ci = jnp.take_along_axis(Cei, di[:, :, None], axis=1)           # (U, M, Dg): Ce⁻¹[d_i, a]
    V_d = (Ci[..., None] * jnp.take_along_axis(TT_d, ti[:, :, None, None], axis=1)).reshape(U, M, Dg * k)
    V = jnp.concatenate([V_d, jnp.take_along_axis(QY_e, at[..., None], axis=1)], -1) * ok[..., None]
    Qmm = (_chain_precision(f, sd, nxt, ti[:, :, None], ti[:, None, :])
           * jnp.take_along_axis(Ci, di[:, None, :], axis=2))
    Qmm = jnp.where(ok[:, :, None] & ok[:, None, :], Qmm, 0.0) + jnp.eye(M, dtype=G.dtype) * (~ok)[:, None, :]
    Lm = jnp.linalg.cholesky(Qmm)
    Km = solve_triangular(Lm, V, lower=True)
    return (G - jnp.einsum("umc,ume->uce", Km, Km),
            ld + 2.0 * jnp.sum(jnp.log(jnp.diagonal(Lm, axis1=-2, axis2=-1)), -1))


def take_gram(cov, design, extra, links, row):
    """The Gram ``[X, e]ᵀ B⁻¹ [X, e]`` (U, Dg·k + c, Dg·k + c) and ``log det B`` (U,) of every take of one bucket.

    ``cov``: a :class:`~bayes_sfc.models.take.TakeCov` (U takes, N syllables, Dg outputs).  ``design``
    (U, N, Dg, k): per output, the k columns of that output's own design (column ``(d, j)`` of the full
    design is ``design[..., d, j]`` on output d's values and 0 on the others); ``extra`` (U, N, Dg, c):
    columns over all outputs (the target).  Both 0 where unobserved.  ``links``: ``(prev, next, miss)`` of
    :func:`chain_links` (``miss`` may have width 0); ``row`` (U, N) bool: the take's syllables.  The full
    design's columns are ordered ``(d, j)``.  Exactly the products of the dense Cholesky whitening of
    :func:`~bayes_sfc.models.take.dense_cov` (without its jitter), up to rounding.
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax.numpy as jnp

    prev, nxt, miss = links
    U, N, Dg = cov.xc.shape
    k, c = design.shape[-1], extra.shape[-1]
    m = cov.m
    mf = m.astype(design.dtype)
    kept = row & m.any(-1)
    f, sd = _steps(jnp.broadcast_to(cov.phi, (U,)), prev)
    sw = jnp.where(m, cov.sw, 1.0)[..., None]                       # S⁻¹: Student-t weights (else 1)
    # the take effects' directions (offset, range gain[, slope]) ride along as more extra columns, removed below
    dirs = [mf[..., None], (cov.xc * mf)[..., None]] + ([] if cov.slp_sd is None else [(cov.pos * mf)[..., None]])
    T = len(dirs)
    Ye = jnp.concatenate([extra] + dirs, axis=-1) / sw
    inn_d = _innovations(design / sw, f, sd, prev, kept)            # (U, N, Dg, k)
    inn_e = _innovations(Ye, f, sd, prev, kept)                     # (U, N, Dg, c + T)
    Lc, Lci = _small_cholesky(cov.Ce)
    Cei = jnp.einsum("uda,ude->uae", Lci, Lci)                      # Ce⁻¹
    xi_e = jnp.einsum("uab,unbj->unaj", Cei, inn_e)
    K = Dg * k
    G_dd = (jnp.einsum("unaj,unbl->uajbl", inn_d, inn_d) * Cei[:, :, None, :, None]).reshape(U, K, K)
    G_de = jnp.einsum("unaj,unal->uajl", inn_d, xi_e).reshape(U, K, c + T)
    G_ee = jnp.einsum("unai,unaj->uij", inn_e, xi_e)
    G = jnp.concatenate([jnp.concatenate([G_dd, G_de], -1),
                         jnp.concatenate([jnp.swapaxes(G_de, 1, 2), G_ee], -1)], 1)   # Yᵀ Q Y
    # log det of the kept syllables' chain (innovation covariances sd_t² Ce) and of S
    ld = (kept.sum(-1) * 2.0 * jnp.sum(jnp.log(jnp.diagonal(Lc, axis1=-2, axis2=-1)), -1)
          + Dg * jnp.sum(jnp.where(kept, 2.0 * jnp.log(sd), 0.0), -1)
          + 2.0 * jnp.sum(jnp.where(m, jnp.log(cov.sw), 0.0), (1, 2)))
    if miss.shape[-1]:
        G, ld = _unvoiced_correction(G, ld, inn_d, xi_e, Cei, f, sd, nxt, miss)
    # take effects (Woodbury): B⁻¹ = A⁻¹ − A⁻¹ Z σ (I + σ Zᵀ A⁻¹ Z σ)⁻¹ σ Zᵀ A⁻¹
    C = K + c
    sig = jnp.stack([cov.off_sd, jnp.broadcast_to(cov.rng_sd, (U,))]
                    + ([] if cov.slp_sd is None else [jnp.broadcast_to(cov.slp_sd, (U,))]), -1)         # (U, T)
    Lt, Lti = _small_cholesky(jnp.eye(T, dtype=design.dtype) + sig[:, :, None] * G[:, C:, C:] * sig[:, None, :])
    Kz = jnp.einsum("uij,ujc->uic", Lti, sig[:, :, None] * G[:, C:, :C])                            # (U, T, C)
    G = G[:, :C, :C] - jnp.einsum("ukc,uke->uce", Kz, Kz)
    ld = ld + 2.0 * jnp.sum(jnp.log(jnp.diagonal(Lt, axis1=-2, axis2=-1)), -1)
    return G, ld
