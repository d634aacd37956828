"""Cost of the take model's collapsed likelihood: closed-form Gram products / dense per-take Cholesky, one run.

Both compute the same log likelihood (``tests/test_take_model.py`` checks values and gradients agree):
:func:`bayes_sfc.models.take.marginal_ll` (the model's: the AR(1) chain's precision in closed form,
``models/take_gram.py``) and
:func:`bayes_sfc.models.take.dense_marginal_ll` (the reference, batched Cholesky factors of every take's
covariance).  Printed: compile time and time per value-and-gradient (best of ``--repeat`` batches), as
ratios Gram / dense, at a fixed parameter point (the prior median), on EmoDB's takes when present, else
the embedded corpus.

Usage: ``python benchmarks/bench_take_likelihood.py [--features DIR] [--repeat N]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_fit import features_dir  # noqa: E402


def likelihood_timings(features: str, *, repeat: int = 5, calls: int = 10) -> dict:
    """Seconds to compile and per call of value-and-gradient, for both likelihoods (one process)."""
    from bayes_sfc.jaxconfig import configure

    configure()
    from functools import partial

    import jax
    import numpyro
    from numpyro.infer.util import constrain_fn, initialize_model

    from bayes_sfc.features.featureset import load_features
    from bayes_sfc.inference.take_fit import take_model_data
    from bayes_sfc.models.take import TakeConfig, dense_marginal_ll, derived, marginal_ll, take_model
    from bayes_sfc.models.take_data import build_take_data

    td = build_take_data(load_features(features))
    data = take_model_data(td)
    config = TakeConfig()
    model = partial(take_model, config=config)
    info = initialize_model(jax.random.PRNGKey(0), model, model_kwargs={"data": data},
                            init_strategy=numpyro.infer.init_to_median)
    params = derived(constrain_fn(model, (), {"data": data}, info.param_info.z), config)
    out = {"takes": int(td.Y.shape[0]), "max_syllables": int(td.Y.shape[1])}
    for name, f in (("gram", marginal_ll), ("dense", dense_marginal_ll)):
        g = jax.jit(jax.value_and_grad(lambda p, f=f: f(p, data, config)))
        t = time.perf_counter()
        c = g.lower(params).compile()
        out[f"{name}_compile"] = time.perf_counter() - t
        jax.block_until_ready(c(params))
        best = float("inf")
        for _ in range(repeat):
            t = time.perf_counter()
            for _ in range(calls):
                r = c(params)
            jax.block_until_ready(r)
            best = min(best, (time.perf_counter() - t) / calls)
        out[f"{name}_grad"] = best
        out[f"{name}_value"] = float(r[0])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--features", default=None)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    feats = features_dir(a.features)
    r = likelihood_timings(feats, repeat=a.repeat)
    print(f"features: {feats}; {r['takes']} takes, up to {r['max_syllables']} syllables")
    print(f"log likelihood, Gram - dense         : {r['gram_value'] - r['dense_value']:+.4f} "
          f"(of {abs(r['dense_value']):.1f})")
    print(f"value+gradient time, Gram / dense    : {r['gram_grad'] / r['dense_grad']:.3f}")
    print(f"compile time, Gram / dense           : {r['gram_compile'] / r['dense_compile']:.2f}")
    print(f"(context: Gram {1e3 * r['gram_grad']:.1f} ms and {r['gram_compile']:.1f} s compile; "
          f"dense {1e3 * r['dense_grad']:.1f} ms and {r['dense_compile']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
