"""The take model: one generative model of an expressive take, given the neutral take it converts.

For every expressive take (style ``s``, actor ``a``, sentence ``j``) and output
``d`` (three f0 points, ``log(1 + C)``, energy; :mod:`bayes_sfc.models.take_data`),
with ``x`` the neutral take's value at the corresponding syllable, ``x̄`` its
utterance mean (per feature group) and ``xc = x − x̄`` (0 where the neutral value
is unvoiced)::

    y[n, d] = x̄_d + xc[n, d]
              + c[s, d] + δc[a, s, d]                       style offset, actor deviation
              + (γ[s, d] + δγ[a, s, d]) · xc[n, d]            style gain on the neutral's own contour
              + h_g(P[n]) · V[s, :, d]                        shape from position (hidden layer)
              + β[j, s, d]                                    sentence × style effect
              + b[take, g] + ρ[take] · xc[n, d]  (f0 only)    take effects: offset / tempo, f0 range
              + e[n, d]                                       residual

- ``h_g`` is a hidden layer of ``H`` logistic units of the inputs ``P``
  (:func:`bayes_sfc.models.take_data.hidden_inputs`: the three ramps, the three
  position features and the neutral syllable's own f0, C and energy), one per
  feature group (melody, rhythm, energy), shared by all styles and actors.
  Hidden-unit symmetry makes pooling separate networks meaningless, so the
  hierarchy pools what refers to the shared units: the output layer.
- **Hierarchy.**  Style level ``c[s] ~ N(c0, τ_cs)``, ``γ[s] ~ N(γ0, τ_γs)``,
  ``V[s] ~ N(V0, τ_V)`` around a global level; actor deviations
  ``δc ~ N(0, τ_ca)``, ``δγ ~ N(0, τ_γa)`` per (actor, style).  A new speaker
  gets fresh deviations: the style-level prediction with the actor spread.
  Actor deviations are an offset and a gain only; with two actors per style,
  actor-specific contour *shapes* are not identifiable.
- **Variance components.**  Sentence × style ``β ~ N(0, σ_β)`` (a new sentence
  draws a fresh one); per take an f0 offset, a tempo offset (``log(1 + C)``), an
  energy offset, and an f0 range gain ``ρ`` (the take-level range scale: the
  GV of the article, as a distribution inside the model); a residual correlated
  across the three f0 points (3 × 3 correlation, LKJ prior) and along the
  syllables (AR(1), one coefficient per feature group).  The nine take-level sds
  (five residual sds, three offset sds, the range sd) are per (actor, style),
  pooled on the log scale: ``log σ[a, s] = μ + τ_s η[s] + τ_a ε[a, s]``.
- **Integrated out.**  Given the hidden layer and the scales, everything in the
  first four lines is linear with a Gaussian prior, and the take effects and the
  residual are Gaussian: the output-layer parameters ``θ_s = (c, γ, V, δc, δγ, β)``
  of each style are integrated out in closed form (the styles are independent
  given the global level), and the take effects too (they sit in each take's
  covariance).  Inference (NUTS or SVI, :mod:`bayes_sfc.inference.take_fit`) runs
  on the hidden layer, the global level and the scales only; ``θ_s`` is then drawn
  from its exact Gaussian conditional (:func:`conditional_theta`).

Everything is vectorised over styles and takes (padded and masked): one compiled
program, no Python loop over groups.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["TakeConfig", "GROUPS", "take_model", "prior_theta", "simulate_bucket", "style_stats", "conditional_theta", "sd_table", "SD_NAMES",
           "hidden", "n_theta"]

#: feature group -> (first output, number of outputs)
GROUPS = (("melody", 0, 3), ("rhythm", 3, 1), ("energy", 4, 1))
#: the nine take-level sds, per (actor, style)
SD_NAMES = ("resid_f0_20", "resid_f0_50", "resid_f0_80", "resid_log1p_C", "resid_energy",
            "take_f0_offset", "take_tempo", "take_energy_offset", "take_f0_range")
#: prior medians of those sds, in model units (values / output scale)
_SD_PRIOR = np.array([0.4, 0.4, 0.4, 0.6, 0.6, 0.3, 0.3, 0.3, 0.2])


class TakeConfig(NamedTuple):
    hidden: int = 8
    w1_scale: float = 1.0
    inputs: str = "neutral"          # the take model reads the neutral take (the article's mode is "ramps")


def n_theta(config: TakeConfig, A: int, J: int) -> int:
    """Length of the per-output block of θ: c, γ, V (H), δc (A), δγ (A), β (J)."""
    return 2 + config.hidden + 2 * A + J


def hidden(P, W1, b1):
    """Hidden features of every group: P (..., R), W1 (G, R, H), b1 (G, H) → (..., G, H)."""
    import jax
    import jax.numpy as jnp

    return jax.nn.sigmoid(jnp.einsum("...r,grh->...gh", P, W1) + b1)


def sd_table(ls_mu, ls_tau, ls_eta, ls_eps, xp=None):
    """(A, S, 9) take-level sds from the log-scale hierarchy."""
    if xp is None:
        import jax.numpy as xp
    return xp.exp(ls_mu + ls_tau[0] * ls_eta[None] + ls_tau[1] * ls_eps)


def _ar1(phi, N: int, xp=None):
    if xp is None:
        import jax.numpy as xp
    k = xp.abs(xp.arange(N)[:, None] - xp.arange(N)[None, :])
    sign = xp.where(k % 2 == 0, 1.0, xp.sign(phi))
    return sign * xp.abs(phi) ** k


def _group_parts(g: int, params: dict, bk: dict, config: TakeConfig, A: int, J: int, *, actor_on: float = 1.0,
                 sentence_on: float = 1.0, xp=None):
    """Design, target, mask and take covariance of feature group ``g`` for the takes of one bucket.

    Returns X (U, n·Dg, Dg·q), z (U, n·Dg), m (U, n·Dg), B (U, n·Dg, n·Dg), the prior mean
    (Dg·q,) and the prior variance (Dg·q,) of θ.  ``xp`` is the array module (default
    ``jax.numpy``; ``numpy`` gives the same values with no compilation, for few draws).
    """
    if xp is None:
        import jax.numpy as xp
    jnp = xp

    name, d0, Dg = GROUPS[g]
    U, N, _ = bk["Y"].shape
    H = config.hidden
    row = bk["row"][..., None]
    y = bk["Y"][..., d0:d0 + Dg]
    m = bk["M"][..., d0:d0 + Dg] & row
    x = bk["X"][..., d0:d0 + Dg]
    xm = bk["XM"][..., d0:d0 + Dg] & row
    xbar = (x * xm).sum((1, 2)) / jnp.maximum(xm.sum((1, 2)), 1)          # (U,)
    xc = jnp.where(xm, x - xbar[:, None, None], 0.0)                      # (U, N, Dg)
    z = jnp.where(m, y - xbar[:, None, None] - xc, 0.0)
    a_ = xp.einsum("...r,rh->...h", bk["P"], params["W1"][g]) + params["b1"][g]
    h = 1.0 / (1.0 + xp.exp(-a_))                                           # (U, N, H) logistic hidden units
    # actor_on / sentence_on = 0: a new actor / sentence (its deviations are drawn apart, see predict_take)
    oa = actor_on * (bk["actor"][:, None] == xp.arange(A)[None]).astype(xp.float32)[:, None, None, :]   # (U,1,1,A)
    oj = sentence_on * (bk["sentence"][:, None] == xp.arange(J)[None]).astype(xp.float32)[:, None, None, :]
    xcd = xc[..., None]
    shape = xc.shape
    phi = jnp.concatenate([jnp.ones(shape + (1,)), xcd, jnp.broadcast_to(h[:, :, None, :], shape + (H,)),
                           jnp.broadcast_to(oa, shape + (A,)), oa * xcd,
                           jnp.broadcast_to(oj, shape + (J,))], axis=-1)     # (U, N, Dg, q)
    q = phi.shape[-1]
    Xd = (phi[..., None, :] * jnp.eye(Dg)[:, :, None]).reshape(U, N * Dg, Dg * q)   # row (n, d), column (d', k)
    mf = m.reshape(U, N * Dg)
    Xd = Xd * mf[..., None]
    zf = z.reshape(U, N * Dg)
    # prior of θ per output: mean (c0, γ0, V0, 0…), variance (τ_cs², τ_γs², τ_V², τ_ca², τ_γa², σ_β²)
    mean = jnp.concatenate([params["c0"][d0:d0 + Dg, None], params["g0"][d0:d0 + Dg, None],
                            params["V0"][d0:d0 + Dg], jnp.zeros((Dg, 2 * A + J))], axis=1)
    t2 = (params["tau"][:, d0:d0 + Dg] ** 2).T                                 # (Dg, 6)
    var = jnp.repeat(t2, np.array([1, 1, H, A, A, J]), axis=1)
    sd = bk["sd"] if "sd" in bk else params["sd"][bk["actor"], bk["style"]]    # (U, 9)
    s_e = sd[:, d0:d0 + Dg]
    R = _ar1(params["phi"][g], N, xp)
    if Dg == 3:
        C3 = params["L3"] @ params["L3"].T
        Ce = s_e[:, :, None] * C3 * s_e[:, None, :]
    else:
        Ce = (s_e ** 2)[..., None]
    B = (R[None, :, None, :, None] * Ce[:, None, :, None, :]).reshape(U, N * Dg, N * Dg)
    B = B + (sd[:, 5 + g] ** 2)[:, None, None]
    if Dg == 3:
        xcf = xc.reshape(U, N * Dg)
        B = B + (sd[:, 8] ** 2)[:, None, None] * xcf[:, :, None] * xcf[:, None, :]
    eye = jnp.eye(N * Dg)
    B = B * (mf[:, :, None] * mf[:, None, :]) + eye * (1.0 - mf[:, None, :]) + 1e-5 * eye
    return Xd, zf, mf, B, mean.reshape(-1), var.reshape(-1)


def prior_theta(params: dict, config: TakeConfig, A: int, J: int, key) -> list:
    """One draw of every style's output layer θ from its prior given the global level: list of (S, p_g)."""
    import jax
    import jax.numpy as jnp

    S = int(params["sd"].shape[1])
    H = config.hidden
    out = []
    for g, (name, d0, Dg) in enumerate(GROUPS):
        mean = jnp.concatenate([params["c0"][d0:d0 + Dg, None], params["g0"][d0:d0 + Dg, None],
                                params["V0"][d0:d0 + Dg], jnp.zeros((Dg, 2 * A + J))], axis=1).reshape(-1)
        t2 = (params["tau"][:, d0:d0 + Dg] ** 2).T
        var = jnp.repeat(t2, np.array([1, 1, H, A, A, J]), axis=1, total_repeat_length=mean.size // Dg).reshape(-1)
        out.append(mean[None] + jnp.sqrt(var)[None] * jax.random.normal(jax.random.fold_in(key, g), (S, mean.size)))
    return out


def simulate_bucket(params: dict, bk: dict, config: TakeConfig, A: int, J: int, thetas: list, key):
    """Simulate the expressive values (U, N, 5), model scale, of one bucket's takes given θ (e.g. from
    :func:`prior_theta`): the contour mean plus take effects and residual path drawn from each take's covariance."""
    import jax
    import jax.numpy as jnp

    U, N, _ = bk["Y"].shape
    full = dict(bk, M=jnp.broadcast_to(bk["row"][..., None], bk["M"].shape))
    ys = []
    for g, (name, d0, Dg) in enumerate(GROUPS):
        Xd, _, _, B, _, _ = _group_parts(g, params, full, config, A, J)
        z = jnp.einsum("unp,up->un", Xd, jnp.asarray(thetas[g])[bk["style"]])
        z = z + jnp.einsum("unm,um->un", jnp.linalg.cholesky(B),
                           jax.random.normal(jax.random.fold_in(key, g), z.shape))
        x = bk["X"][..., d0:d0 + Dg]
        xm = bk["XM"][..., d0:d0 + Dg] & bk["row"][..., None]
        xbar = (x * xm).sum((1, 2)) / jnp.maximum(xm.sum((1, 2)), 1)
        xc = jnp.where(xm, x - xbar[:, None, None], 0.0)
        ys.append(z.reshape(U, N, Dg) + xbar[:, None, None] + xc)
    return jnp.concatenate(ys, axis=-1)


def style_stats(params: dict, data: dict, config: TakeConfig, g: int):
    """Per-style sufficient statistics of group ``g`` after whitening each take.

    Returns (log marginal likelihood per style (S,), precision Q (S, p, p), u (S, p),
    Cholesky factor of Q, prior mean (p,)); the conditional of θ_s is ``N(mean + Q⁻¹ u, Q⁻¹)``.
    """
    import jax
    import jax.numpy as jnp
    from jax.scipy.linalg import solve_triangular

    S, A, J = data["n_styles"], data["n_actors"], data["n_sentences"]
    WtW = u = rr = logdetB = n_obs = 0.0
    for bk in data["buckets"]:
        Xd, z, m, B, mean, var = _group_parts(g, params, bk, config, A, J)
        Lb = jnp.linalg.cholesky(B)
        W = solve_triangular(Lb, Xd, lower=True)                               # (U, n, p)
        r = solve_triangular(Lb, (z - Xd @ mean)[..., None], lower=True)[..., 0]
        seg = lambda v: jax.ops.segment_sum(v, bk["style"], num_segments=S)   # noqa: E731
        WtW = WtW + seg(jnp.einsum("unp,unq->upq", W, W))
        u = u + seg(jnp.einsum("unp,un->up", W, r))
        rr = rr + seg(jnp.sum(r ** 2, -1))
        logdetB = logdetB + seg(2.0 * jnp.sum(jnp.log(jnp.diagonal(Lb, axis1=-2, axis2=-1)), -1))
        n_obs = n_obs + seg(m.sum(-1))
    Q = WtW + jnp.diag(1.0 / var)
    Lq = jnp.linalg.cholesky(Q)
    v = solve_triangular(Lq, u[..., None], lower=True)[..., 0]
    logdetQ = 2.0 * jnp.sum(jnp.log(jnp.diagonal(Lq, axis1=-2, axis2=-1)), axis=-1)
    ll = -0.5 * (rr - jnp.sum(v ** 2, -1) + logdetB + jnp.sum(jnp.log(var)) + logdetQ
                 + n_obs * jnp.log(2 * jnp.pi))
    return ll, Q, u, Lq, mean


def take_model(data: dict, *, config: TakeConfig = TakeConfig()):
    """numpyro model of every expressive take, output layer and take effects integrated out.

    ``data`` holds ``buckets`` (:func:`bayes_sfc.models.take_data.buckets`, as jnp)
    and the ints ``n_styles, n_actors, n_sentences``.
    """
    import jax.numpy as jnp
    import numpyro
    import numpyro.distributions as dist

    S = data["n_styles"]
    A = data["n_actors"]
    R = data["buckets"][0]["P"].shape[-1]
    H = config.hidden
    G = len(GROUPS)
    W1 = config.w1_scale * numpyro.sample("W1", dist.Normal(0.0, 1.0).expand([G, R, H]).to_event(3))
    b1 = config.w1_scale * numpyro.sample("b1", dist.Normal(0.0, 1.0).expand([G, H]).to_event(2))
    c0 = numpyro.sample("c0", dist.Normal(0.0, 1.0).expand([5]).to_event(1))
    g0 = numpyro.sample("g0", dist.Normal(0.0, 0.5).expand([5]).to_event(1))
    V0 = numpyro.sample("V0", dist.Normal(0.0, 1.0 / np.sqrt(H)).expand([5, H]).to_event(2))
    tau_scale = jnp.array([1.0, 0.5, 1.0 / np.sqrt(H), 0.5, 0.3, 0.5])[:, None]
    tau = tau_scale * numpyro.sample("tau_raw", dist.HalfNormal(1.0).expand([6, 5]).to_event(2))
    ls_mu = numpyro.sample("ls_mu", dist.Normal(jnp.log(jnp.asarray(_SD_PRIOR)), 1.0).to_event(1))
    ls_tau = 0.5 * numpyro.sample("ls_tau_raw", dist.HalfNormal(1.0).expand([2, 9]).to_event(2))
    ls_eta = numpyro.sample("ls_eta", dist.Normal(0.0, 1.0).expand([S, 9]).to_event(2))
    ls_eps = numpyro.sample("ls_eps", dist.Normal(0.0, 1.0).expand([A, S, 9]).to_event(3))
    u_phi = numpyro.sample("phi_raw", dist.Beta(2.0, 2.0).expand([G]).to_event(1))
    phi = -0.5 + 1.45 * u_phi
    L3 = numpyro.sample("L3", dist.LKJCholesky(3, concentration=2.0))
    params = {"W1": W1, "b1": b1, "c0": c0, "g0": g0, "V0": V0, "tau": tau, "phi": phi, "L3": L3,
              "sd": sd_table(ls_mu, ls_tau, ls_eta, ls_eps)}
    total = 0.0
    for g in range(G):      # three feature groups of different widths: three blocks of one program
        ll = style_stats(params, data, config, g)[0]
        total = total + jnp.sum(ll)
    numpyro.factor("marginal", total)


def derived(draw: dict, config: TakeConfig, xp=None) -> dict:
    """The deterministic parameters of one draw of the sampled sites (``xp``: jax.numpy by default, or numpy)."""
    if xp is None:
        import jax.numpy as xp
    H = config.hidden
    tau_scale = xp.asarray(np.array([1.0, 0.5, 1.0 / np.sqrt(H), 0.5, 0.3, 0.5])[:, None])
    return {"W1": config.w1_scale * draw["W1"], "b1": config.w1_scale * draw["b1"], "c0": draw["c0"],
            "g0": draw["g0"], "V0": draw["V0"], "tau": tau_scale * draw["tau_raw"],
            "phi": -0.5 + 1.45 * draw["phi_raw"], "L3": draw["L3"],
            "sd": sd_table(draw["ls_mu"], 0.5 * draw["ls_tau_raw"], draw["ls_eta"], draw["ls_eps"], xp)}


def conditional_theta(draw: dict, data: dict, config: TakeConfig, key):
    """One exact draw of θ_s (every style) per group from its Gaussian conditional: list of (S, p_g)."""
    import jax
    import jax.numpy as jnp
    from jax.scipy.linalg import solve_triangular

    params = derived(draw, config)
    out = []
    for g in range(len(GROUPS)):
        _, Q, u, Lq, mean = style_stats(params, data, config, g)
        mu = mean[None] + jax.scipy.linalg.cho_solve((Lq, True), u[..., None])[..., 0]
        e = jax.random.normal(jax.random.fold_in(key, g), mu.shape)
        out.append(mu + solve_triangular(jnp.swapaxes(Lq, -1, -2), e[..., None], lower=False)[..., 0])
    return out
