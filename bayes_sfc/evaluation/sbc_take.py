"""Simulation-based calibration of the take model (Talts et al. 2018).

Each replication draws every parameter from the prior, simulates expressive
takes *at the shape of a real data set* (its takes, lengths, neutral inputs and
unvoiced masks: :func:`bayes_sfc.models.take.simulate_bucket`), refits the
model to the simulated values, and ranks the true value of each quantity among
the posterior draws.  With a calibrated posterior the ranks are uniform; the
χ² test over 10 bins is reported per quantity:

- ``style_offset``: the style-level offset ``c[s, d]`` of every style and output;
- ``style_gain``: the style-level gain ``γ[s, d]`` on the neutral's own contour;
- ``style_mean``: each style's mean predicted value of each output over the data's syllables (the mean of
  the contour means of the style's takes, :func:`~bayes_sfc.inference.take_fit.contour_cells`).  The raw
  offset ``c[s, d]`` is the output layer's bias, which trades off with the hidden units' weights (logistic
  units have means near 0.5); this is the style effect the data identify;
- ``scales``: the global log-sds ``ls_mu`` (residuals, take effects, range and, with the take slope, slope);
- ``contours``: the contour means of a fixed random subset of the training
  takes' values.

Posterior draws are thinned to ``num_draws`` (ranks 0 … num_draws).
"""

from __future__ import annotations

import io
import json
import logging
from functools import partial
from pathlib import Path

import numpy as np
from scipy import stats

from ..inference.svi import fit_svi_batched
from ..inference.take_fit import (N_BUCKETS, TAKE_GUIDE, TAKE_LR, TAKE_LR_END, TAKE_STEPS, _theta_and_contours, contour_cells,
                                  contour_rows, contour_values, start_values, take_model_data)
from ..io import atomic_write_bytes
from ..models.take import GROUPS, TakeConfig, derived, n_theta, prior_theta, simulate_bucket, take_model
from ..models.take_data import TakeData, buckets
from ..models.take_posterior import SITES, model_sites
from ..progress import bar
from ..seeds import numpy_rng, subkeys

logger = logging.getLogger(__name__)

__all__ = ["simulate_take_data", "run_sbc", "rank_uniformity"]


def simulate_take_data(td: TakeData, *, key, config: TakeConfig = TakeConfig()) -> tuple[TakeData, dict]:
    """One prior-predictive data set at the shape of ``td``: (simulated TakeData, the true values)."""
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp
    from numpyro.infer import Predictive

    data = take_model_data(td)
    k = subkeys(key, ("prior", "theta", "simulate"))    # the prior draw, its θ, the simulated values
    k_prior, k_theta, k_sim = k["prior"], k["theta"], k["simulate"]
    prior = Predictive(take_model, num_samples=1)(k_prior, data=data, config=config)
    draw = {k: v[0] for k, v in prior.items() if k != "marginal"}
    p = derived(draw, config)
    A, J = data["n_actors"], data["n_sentences"]
    thetas = prior_theta(p, config, A, J, k_theta)
    Y = np.zeros_like(td.Y)
    for b, (bk_np, bk) in enumerate(zip(buckets(td, n_buckets=N_BUCKETS), data["buckets"])):
        y = np.asarray(simulate_bucket(p, bk, config, A, J, thetas, jax.random.fold_in(k_sim, b)))
        Y[bk_np["take"], :y.shape[1]] = y                 # model units (values / scale), like td.Y
    Y = np.where(td.M, Y, 0.0)
    sim = td._replace(Y=Y)
    truth = {"draw": {k: np.asarray(v) for k, v in draw.items()}, "thetas": [np.asarray(t) for t in thetas],
             "contours": np.asarray(contour_values(p, thetas, take_model_data(sim), config))}
    return sim, truth


def rank_uniformity(ranks: np.ndarray, n_draws: int, *, bins: int = 10) -> dict:
    """χ² test that ranks in 0 … n_draws are uniform (counts in ``bins`` bins)."""
    r = np.asarray(ranks, float).ravel()
    counts, _ = np.histogram(r / (n_draws + 1), bins=bins, range=(0.0, 1.0))
    chi = stats.chisquare(counts)
    return {"n": int(r.size), "counts": counts.tolist(), "chi2": float(chi.statistic), "p_value": float(chi.pvalue)}


def _load_checkpoint(path, meta: dict) -> dict[int, dict]:
    """Ranks of the data sets a previous run with the same settings finished (``{}`` if none)."""
    path = Path(path)
    if not path.is_file():
        return {}
    try:
        with np.load(path, allow_pickle=False) as z:
            saved = json.loads(str(z["meta"]))
            if saved != meta:
                logger.warning("%s: SBC checkpoint of other settings, starting afresh", path)
                return {}
            ids = z["ids"].tolist()
            return {i: {k: z[k][n] for k in _QUANTITIES} for n, i in enumerate(ids)}
    except (OSError, ValueError, KeyError) as e:
        logger.warning("%s: unreadable SBC checkpoint (%s), starting afresh", path, e)
        return {}


def _save_checkpoint(path, meta: dict, done: dict[int, dict]) -> None:
    ids = sorted(done)
    buf = io.BytesIO()
    np.savez(buf, meta=np.asarray(json.dumps(meta, sort_keys=True)), ids=np.asarray(ids, np.int64),
             **{k: np.stack([done[i][k] for i in ids]) for k in _QUANTITIES})
    atomic_write_bytes(path, buf.getvalue())


_QUANTITIES = ("style_offset", "style_gain", "style_mean", "scales", "contours")


def run_sbc(td: TakeData, *, key, n_datasets: int = 100, steps: int = TAKE_STEPS, lr: float = TAKE_LR,
            lr_end: float | None = TAKE_LR_END, guide=TAKE_GUIDE, num_draws: int = 99, n_contour_values: int = 40,
            config: TakeConfig = TakeConfig(), batch: int = 10, progress: bool = False, checkpoint=None) -> dict:
    # over 60 lines: a 16-line docstring (the keys and the checkpoint); the body (~50 lines) is one loop over batches: simulate, refit in one vectorised program, rank (_ranks), checkpoint
    """SBC of the SVI fit of the take model at the shape of ``td`` (module docstring).

    The data sets are refitted ``batch`` at a time in one vectorised program
    (:func:`bayes_sfc.inference.svi.fit_svi_batched`, the same guide, optimiser, step-size schedule
    (``guide``, ``steps``, ``lr``, ``lr_end``: :func:`~bayes_sfc.inference.take_fit.fit_take`'s defaults) and starting
    values (:func:`~bayes_sfc.inference.take_fit.start_values`) as
    :func:`~bayes_sfc.inference.take_fit.fit_take`); data set *i* is simulated and fitted with keys
    derived from ``key`` and ``i`` alone, so the same ``key`` and ``batch`` give the same ranks.

    Keys: ``key`` is split once into ``datasets`` and ``contour_pick`` (the numpy stream that picks
    the contour values ranked); data set *i* has ``fold_in(datasets, i)``, split into ``simulate``
    (:func:`simulate_take_data`), ``fit`` (its SVI fit) and ``contours`` (the draws of X θ).

    ``checkpoint`` (a path): the ranks of every finished batch are saved there (npz, written
    atomically), and a run with the same key, settings and data shape resumes from it, skipping the
    data sets already done; a checkpoint of other settings is ignored (and replaced).
    """
    # lazy: JAX and numpyro load at call time, after configure_jax() (bayes_sfc.jaxconfig)
    import jax
    import jax.numpy as jnp

    A, J = len(td.actors), len(td.sentences)
    q = n_theta(config, A, J)
    root = subkeys(key, ("datasets", "contour_pick"))
    rng = numpy_rng(root["contour_pick"])

    def keys_of(i):         # data set i: its own keys, whatever the batch
        return subkeys(jax.random.fold_in(root["datasets"], i), ("simulate", "fit", "contours"))
    base = take_model_data(td)
    model = partial(take_model, config=config)
    init = start_values(config, base)      # fit_take's starting values
    meta = {"key": np.asarray(jax.random.key_data(key) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
                              else key).tolist(),
            "steps": steps, "lr": lr, "lr_end": lr_end, "start": "start_values", "num_draws": num_draws, "n_contour_values": n_contour_values, "batch": batch,
            "contours_of": "draw", "keys": "named subkeys", "quantities": list(_QUANTITIES), "contour_pick": "real syllables",
            "config": list(config), "shape": [int(td.Y.shape[0]), int(td.Y.shape[1]), A, J, len(td.styles)]}
    meta = json.loads(json.dumps(meta))       # as the checkpoint gives it back (tuples in the config → lists)
    done = _load_checkpoint(checkpoint, meta) if checkpoint is not None else {}
    resumed = sum(i in done for i in range(n_datasets))

    def make_kwargs(ys):
        return {"data": {**base, "buckets": [dict(bk, Y=y) for bk, y in zip(base["buckets"], ys)]}}

    pick = None
    with bar(total=n_datasets, desc="SBC", unit="data set", enabled=progress) as pb:
        for start in range(0, n_datasets, batch):
            ids = list(range(start, min(n_datasets, start + batch)))
            if all(i in done for i in ids):
                pb.update(len(ids))
                continue
            ks = {i: keys_of(i) for i in ids}
            sims, truths = zip(*[simulate_take_data(td, key=ks[i]["simulate"], config=config) for i in ids])
            ys = [jnp.stack([take_model_data(sim)["buckets"][b]["Y"] for sim in sims])
                  for b in range(len(base["buckets"]))]
            fit_keys = jnp.stack([ks[i]["fit"] for i in ids])
            fits = fit_svi_batched(model, make_kwargs, ys, keys=fit_keys, steps=steps, lr=lr, lr_end=lr_end,
                                   num_draws=num_draws, init_values=init, guide=guide)
            for j, (i, truth, draws) in enumerate(zip(ids, truths, fits)):
                data = make_kwargs([y[j] for y in ys])["data"]
                # the true contour X θ (θ drawn from its prior) is ranked among posterior draws of X θ, not
                # among conditional means E[X θ | scales, data], which are narrower (the first full run,
                # stop 6, ranked those: 2308 of 4000 ranks in the lowest bin)
                thetas, c = _theta_and_contours({k: draws[k] for k in model_sites(config)}, data, config,
                                                ks[i]["contours"], of="draw")
                if pick is None:        # among real syllables: a padded entry is 0 in truth and draws (a tie)
                    real = np.flatnonzero(contour_rows(data))
                    pick = rng.choice(real, min(n_contour_values, real.size), replace=False)
                    cells = contour_cells(data)
                done[i] = _ranks(thetas, c, draws, truth, q=q, pick=pick, cells=cells)
            if checkpoint is not None:
                _save_checkpoint(checkpoint, meta, done)
            pb.update(len(ids))
    ranks = {k: [done[i][k] for i in range(n_datasets)] for k in _QUANTITIES}
    return {"n_datasets": n_datasets, "steps": steps, "lr": lr, "lr_end": lr_end, "num_draws": num_draws,
            "batch": batch, "resumed": resumed,
            **{k: rank_uniformity(np.concatenate([np.ravel(x) for x in v]), num_draws) for k, v in ranks.items()}}


def _cell_means(contours: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(..., n_cells) means of ``contours`` (..., entries) over each (style, output) cell of ``cells``."""
    ok = cells >= 0
    n = int(cells.max()) + 1
    onehot = (cells[ok][:, None] == np.arange(n)[None]).astype(float)
    cnt = onehot.sum(0)
    return (np.asarray(contours)[..., ok] @ onehot)[..., cnt > 0] / cnt[cnt > 0]


def _ranks(thetas: list, contours: np.ndarray, draws: dict, truth: dict, *, q: int, pick: np.ndarray,
           cells: np.ndarray) -> dict:
    """Ranks of one data set's true values among its posterior draws: the style-level offset and gain of
    every (style, output), each style's mean predicted value per output (``cells``: :func:`contour_cells`),
    the global log-sds, and the contour values ``pick``."""
    r = {"style_offset": [], "style_gain": []}
    for g, (name, d0, Dg) in enumerate(GROUPS):
        th, tt = thetas[g], truth["thetas"][g]              # (S, styles, Dg·q), (styles, Dg·q)
        for d in range(Dg):
            for col, what in ((d * q + 0, "style_offset"), (d * q + 1, "style_gain")):
                r[what].append((th[:, :, col] < tt[None, :, col]).sum(0))
    return {"style_offset": np.concatenate(r["style_offset"]), "style_gain": np.concatenate(r["style_gain"]),
            "style_mean": (_cell_means(contours, cells) < _cell_means(truth["contours"], cells)[None]).sum(0),
            "scales": (draws["ls_mu"] < truth["draw"]["ls_mu"][None]).sum(0),
            "contours": (contours[:, pick] < truth["contours"][None, pick]).sum(0)}
