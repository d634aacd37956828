"""NUTS on the take model of a whole corpus at a chosen draw budget, against SVI in the same run.

Runs :func:`bayes_sfc.reports.generators_take.nuts_vs_svi` (what ``bayes-sfc report generators --only nuts``
runs, at the report's fixed 200 + 600 draws) with the warm-up and draw counts given here, and prints its
markdown: NUTS wall time and its ratio to the SVI fit's, divergences, tree sizes, the worst r-hat and the
smallest bulk ESS over the predicted contour values, and SVI's intervals against NUTS's.  Issue 10 asks for
r-hat ≤ 1.01 and bulk ESS ≥ 400 on predicted contours, no divergence, in ≤ 10 min on 2 cores: this
script finds the budget that does it.

Usage: ``python benchmarks/bench_nuts.py [--features DIR] [--warmup 200] [--samples 400] [--seed 0]
[--config nuts|default] [--target-accept P] [--chains vectorized,threads]``
(EmoDB's takes when present, else the embedded corpus; ~10 min on 2 cores at the defaults).
``--chains`` runs NUTS once per chain method named (:data:`~bayes_sfc.inference.nuts.CHAIN_METHODS`), in this one
process, and prints each one's NUTS wall time as a ratio to the first's.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_fit import features_dir  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--features", default=None, help="feature-set folder (default: EmoDB, else the embedded corpus)")
    ap.add_argument("--warmup", type=int, default=200, help="NUTS warm-up draws per chain")
    ap.add_argument("--samples", type=int, default=400, help="NUTS draws kept per chain")
    ap.add_argument("--depth", type=int, default=8, help="maximum tree depth")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", choices=("nuts", "default"), default="nuts",
                    help="the model: the report's NUTS_CONFIG (Gaussian residuals) or fit's default TakeConfig() "
                         "(Student-t rhythm residuals: one more weight per syllable for NUTS to sample)")
    ap.add_argument("--target-accept", type=float, default=None,
                    help="NUTS's target acceptance probability (default: the report's NUTS_OPTIONS, else fit_take's)")
    ap.add_argument("--chains", default=None,
                    help="comma-separated chain methods to compare in this run (default: the report's NUTS_OPTIONS)")
    a = ap.parse_args(argv)

    from bayes_sfc.jaxconfig import configure

    configure()
    import jax

    from bayes_sfc.features.featureset import load_features
    from bayes_sfc.inference.take_fit import TAKE_STEPS
    from bayes_sfc.models.take import TakeConfig
    from bayes_sfc.reports.generators_take import NUTS_CONFIG, NUTS_OPTIONS, nuts_markdown, nuts_vs_svi

    features = features_dir(a.features)
    fs = load_features(features)
    opts = dict(NUTS_OPTIONS, **({} if a.target_accept is None else {"nuts_target_accept": a.target_accept}))
    methods = a.chains.split(",") if a.chains else [opts.get("nuts_chains", "vectorized")]
    walls = []
    for m in methods:
        n = nuts_vs_svi(fs, key=jax.random.PRNGKey(a.seed), steps=TAKE_STEPS, num_draws=200,
                        num_warmup=a.warmup, num_samples=a.samples, max_tree_depth=a.depth,
                        config=NUTS_CONFIG if a.config == "nuts" else TakeConfig(),
                        nuts_options=dict(opts, nuts_chains=m))
        walls.append(n["nuts_wall_s"])
        print(f"features: {features}; model: {a.config}; chains: {m}")
        print("\n".join(nuts_markdown(n)))
    if len(methods) > 1:
        print("NUTS wall time / " + methods[0] + ": " + ", ".join(f"{m} {w / walls[0]:.2f}" for m, w in zip(methods, walls)))


if __name__ == "__main__":
    main()
