"""Fitting speed, as ratios measured in one run (EmoDB if present, else the embedded corpus).

Prints
- cold JIT compile time of the SVI fit (a fresh process with JAX's persistent
  compilation cache off) and its share of the fit;
- SVI fit wall time / deterministic-baseline fit wall time (same data, same process);
- NUTS wall time / SVI wall time for a short NUTS run (``--nuts-warmup``/``--nuts-samples``).

Usage: ``python benchmarks/bench_fit.py [--features DIR] [--steps N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, time, warnings
warnings.filterwarnings("ignore")
from bayes_sfc.jaxconfig import configure; configure()
import jax
from bayes_sfc.features.featureset import load_features
from bayes_sfc.models.data import build_data
from bayes_sfc.inference.fit import fit_generators
from bayes_sfc.models.baseline import fit_baseline
d = build_data(load_features(sys.argv[1]))
steps = int(sys.argv[2])
t = time.perf_counter(); post, _ = fit_generators(d, key=jax.random.PRNGKey(0), steps=steps); svi = time.perf_counter() - t
t = time.perf_counter(); b = fit_baseline(d, key=jax.random.PRNGKey(1), steps=3000); base = time.perf_counter() - t
print(json.dumps({"svi_wall": svi, "svi_compile": post.inference["timing"]["compile_s"],
                  "svi_run": post.inference["timing"]["run_s"], "baseline_wall": base,
                  "baseline_compile": b.info.get("compile_s")}))
"""


def _features(path: str | None) -> str:
    if path:
        return path
    emodb = ROOT.parent / "shared" / "data" / "emodb"
    out = Path(os.environ.get("TMPDIR", "/tmp")) / ("bench_features_emodb" if emodb.is_dir() else "bench_features_synth")
    if not (out / "features.json").is_file():
        spec = f"emodb:{emodb}" if emodb.is_dir() else "synthetic:0"
        subprocess.run([sys.executable, "-m", "bayes_sfc", "extract", spec, "--out", str(out), "--force", "--quiet"],
                       check=True, stdout=subprocess.DEVNULL)
    return str(out)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--features", default=None)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--nuts-warmup", type=int, default=100)
    ap.add_argument("--nuts-samples", type=int, default=100)
    args = ap.parse_args()
    feats = _features(args.features)
    env = dict(os.environ, BAYES_SFC_JAX_CACHE="0")
    cold = json.loads(subprocess.run([sys.executable, "-c", _CHILD, feats, str(args.steps)], env=env, check=True,
                                     capture_output=True, text=True).stdout.strip().splitlines()[-1])
    warm_env = dict(os.environ)
    warm = json.loads(subprocess.run([sys.executable, "-c", _CHILD, feats, str(args.steps)], env=warm_env, check=True,
                                     capture_output=True, text=True).stdout.strip().splitlines()[-1])

    import warnings

    warnings.filterwarnings("ignore")
    from bayes_sfc.jaxconfig import configure

    configure()
    import jax

    from bayes_sfc.features.featureset import load_features
    from bayes_sfc.inference.fit import fit_generators
    from bayes_sfc.models.data import build_data

    d = build_data(load_features(feats))
    t = time.perf_counter()
    post, _ = fit_generators(d, key=jax.random.PRNGKey(0), method="nuts", num_warmup=args.nuts_warmup,
                             num_samples=args.nuts_samples)
    nuts = time.perf_counter() - t
    print(f"features: {feats}; SVI {args.steps} steps; baseline 3000 steps")
    print(f"cold compile (no persistent cache)   : {cold['svi_compile']:.2f} s = {cold['svi_compile'] / cold['svi_wall']:.0%} of the SVI fit")
    print(f"SVI fit / baseline fit, cold process : {cold['svi_wall'] / cold['baseline_wall']:.2f}")
    print(f"SVI fit / baseline fit, warm cache   : {warm['svi_wall'] / warm['baseline_wall']:.2f}")
    print(f"compile cold / warm                  : {cold['svi_compile'] / warm['svi_compile']:.1f}")
    print(f"NUTS ({args.nuts_warmup}+{args.nuts_samples} x 2 chains) / SVI fit : {nuts / cold['svi_wall']:.1f}  "
          f"(worst predictive r-hat {post.inference['diagnostics']['predictive_rhat_max']:.3f})")
    print(f"(context: SVI {cold['svi_wall']:.1f} s, baseline {cold['baseline_wall']:.1f} s, NUTS {nuts:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
