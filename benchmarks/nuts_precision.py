"""Leapfrog energy errors of the collapsed take model in float32 and float64, one run.

Why NUTS runs the take model in float64 (``fit_take(nuts_precision=...)``, issue 10 notes): Hamiltonian
trajectories need the potential's gradient to be exact well below the energy-error tolerance.  This script
fits SVI once (float32, the toolkit's default), holds the hidden layer at its mean, and from one SVI draw
runs leapfrog trajectories under the SVI draws' covariance as the metric (a well-adapted mass matrix), in
both precisions from the same start and the same momenta.  Printed per step size: the largest absolute
energy error over 64 steps (NaN counted as infinite), float32 and float64, and their ratio; and the
directional derivative of the potential against a central finite difference in both precisions.

Usage: ``python benchmarks/nuts_precision.py [--features DIR] [--steps N] [--repeats R]`` (EmoDB's takes
when present, else the embedded corpus; a few minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_fit import features_dir  # noqa: E402

STEP_SIZES = (0.025, 0.05, 0.1, 0.2)
N_LEAPFROG = 64


def energy_errors(features: str, *, svi_steps: int = 3000, repeats: int = 2, seed: int = 0) -> dict:
    """Max |energy error| per (precision, step size) over ``repeats`` trajectories of 64 steps."""
    from bayes_sfc.jaxconfig import configure

    configure()
    from functools import partial

    import jax
    import jax.numpy as jnp
    from jax.flatten_util import ravel_pytree
    from numpyro.handlers import condition
    from numpyro.infer.util import potential_energy, unconstrain_fn

    from bayes_sfc.features.featureset import load_features
    from bayes_sfc.inference.nuts import unconstrained_covariance
    from bayes_sfc.inference.svi import fit_svi
    from bayes_sfc.inference.take_fit import take_model_data
    from bayes_sfc.models.take import TakeConfig, take_model
    from bayes_sfc.models.take_data import build_take_data
    from bayes_sfc.models.take_posterior import SITES

    data = take_model_data(build_take_data(load_features(features)))
    model = partial(take_model, config=TakeConfig())
    key_svi, key_cov = jax.random.split(jax.random.PRNGKey(seed))
    sv = fit_svi(model, {"data": data}, key=key_svi, steps=svi_steps, guide="lowrank", num_draws=1000)
    out = {"svi_steps": svi_steps, "repeats": repeats, "leapfrog_steps": N_LEAPFROG}
    for precision in ("float32", "float64"):
        with jax.enable_x64(precision == "float64"):
            dt = np.float64 if precision == "float64" else np.float32
            fixed = {k: jnp.asarray(np.mean(sv.draws[k], axis=0).astype(dt)) for k in ("W1", "b1")}
            sampled = [k for k in SITES if k not in fixed]
            m = condition(model, data=fixed)
            C = unconstrained_covariance(m, {"data": data}, {k: sv.draws[k] for k in sampled}, key=key_cov,
                                         shrink=0.0)
            u0 = unconstrain_fn(m, (), {"data": data}, {k: jnp.asarray(sv.draws[k][0].astype(dt)) for k in sampled})
            flat, unravel = ravel_pytree(u0)
            U = jax.jit(lambda x: potential_energy(m, (), {"data": data}, unravel(x)))
            G = jax.jit(jax.grad(lambda x: potential_energy(m, (), {"data": data}, unravel(x))))
            Cj = jnp.asarray(C.astype(dt))
            Lc = np.linalg.cholesky(C + 1e-9 * np.eye(len(C)))
            v = jnp.asarray((Lc @ np.random.default_rng(seed + 1).standard_normal(flat.size)).astype(dt))
            h = 1e-3
            out[f"{precision}_dir_derivative"] = {"analytic": float(G(flat) @ v),
                                                  "finite_difference": float((U(flat + h * v) - U(flat - h * v))
                                                                             / (2 * h))}
            # the same momenta in both precisions
            z = np.random.default_rng(seed + 2).standard_normal((repeats, flat.size))
            for eps in STEP_SIZES:
                worst = 0.0
                for r in range(repeats):
                    x = flat
                    p = jnp.asarray(np.linalg.solve(Lc.T, z[r]).astype(dt))
                    H0 = U(x) + 0.5 * p @ (Cj @ p)
                    g = G(x)
                    for _ in range(N_LEAPFROG):
                        p = p - 0.5 * eps * g
                        x = x + eps * (Cj @ p)
                        g = G(x)
                        p = p - 0.5 * eps * g
                        err = float(U(x) + 0.5 * p @ (Cj @ p) - H0)
                        worst = max(worst, abs(err) if np.isfinite(err) else np.inf)
                out[f"{precision}_eps{eps}"] = worst
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--features", default=None)
    ap.add_argument("--steps", type=int, default=3000, help="SVI steps (default 3000)")
    ap.add_argument("--repeats", type=int, default=2, help="trajectories per step size (default 2)")
    args = ap.parse_args(argv)
    r = energy_errors(features_dir(args.features), svi_steps=args.steps, repeats=args.repeats)
    print(f"SVI {r['svi_steps']} steps; hidden layer held at its mean; metric: SVI covariance; "
          f"{r['leapfrog_steps']} leapfrog steps, {r['repeats']} trajectories per step size")
    for p in ("float32", "float64"):
        d = r[f"{p}_dir_derivative"]
        print(f"{p}: directional derivative {d['analytic']:.4f}, finite difference {d['finite_difference']:.4f}")
    print("| step size | max |ΔH| float32 | max |ΔH| float64 | float32 / float64 |")
    print("|---|---|---|---|")
    for eps in STEP_SIZES:
        a, b = r[f"float32_eps{eps}"], r[f"float64_eps{eps}"]
        print(f"| {eps} | {a:.3g} | {b:.3g} | {a / b if b > 0 else float('inf'):.3g} |")


if __name__ == "__main__":
    main()
