"""Fitting speed, as ratios measured in one run (EmoDB if present, else the embedded corpus).

Prints
- cold JIT compile time of the SVI fit (a fresh process with JAX's persistent
  compilation cache off) and its share of the fit: the up-front compile the
  package reports (``jit(svi.init)`` + the step chunk) and every compile JAX
  logs during the fit (trace + lowering + XLA, ``jax.monitoring`` events);
- SVI fit wall time / deterministic-baseline fit wall time (same data, same
  process), cold and with a warm persistent cache, for the ramps-only
  generators and for the take model (``fit_take``, the default ``fit``'s
  acoustic model), the warm figures from the second process with the cache on (the first fills it);
- the take model's refit / the baseline's refit: a second fit of each in the cold process, its
  programs compiled (what every fold after the first of a report pays; issue 10 asks for ≤ 2);
- NUTS wall time / SVI wall time for a short NUTS run (``--nuts-warmup``/``--nuts-samples``,
  2 vectorised chains, maximum tree depth 8), in the same cold process as the SVI fit.

Usage: ``python benchmarks/bench_fit.py [--features DIR] [--steps N] [--nuts-samples 0]`` (0: no NUTS run).
:func:`fit_timings_subprocess` is also used by ``bench_all.py``.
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
EMODB = ROOT.parent / "shared" / "data" / "emodb"


def features_dir(path: str | None) -> str:
    """``path``, or a feature set of EmoDB (else the embedded corpus) extracted once into ``$TMPDIR``."""
    if path:
        return path
    out = Path(os.environ.get("TMPDIR", "/tmp")) / ("bench_features_emodb" if EMODB.is_dir() else "bench_features_synth")
    if not (out / "features.json").is_file():
        spec = f"emodb:{EMODB}" if EMODB.is_dir() else "synthetic:0"
        subprocess.run([sys.executable, "-m", "bayes_sfc", "extract", spec, "--out", str(out), "--force", "--quiet"],
                       check=True, stdout=subprocess.DEVNULL)
    return str(out)


class CompileClock:
    """Sum of the compile times JAX reports (trace, lowering to MLIR, XLA compile) while entered.

    Nested traces may be counted twice; tracing is a small part of the total.
    """

    EVENTS = ("/jax/core/compile/jaxpr_trace_duration", "/jax/core/compile/jaxpr_to_mlir_module_duration",
              "/jax/core/compile/backend_compile_duration")

    def __init__(self):
        import jax.monitoring

        self.seconds, self.compiles, self._on = 0.0, 0, False
        jax.monitoring.register_event_duration_secs_listener(self._hear)

    def _hear(self, event: str, duration: float, **_):
        if self._on and event in self.EVENTS:
            self.seconds += duration
            self.compiles += event == self.EVENTS[-1]

    def __enter__(self):
        self.seconds, self.compiles, self._on = 0.0, 0, True
        return self

    def __exit__(self, *exc):
        self._on = False


def fit_timings(features: str, *, steps: int = 3000, baseline_steps: int = 3000, nuts_warmup: int = 0,
                nuts_samples: int = 0, seed: int = 0, take: bool = True) -> dict:
    """Time an SVI fit, a baseline fit and (optionally) a short NUTS run in this process.

    Parameters
    ----------
    features : str
        A saved feature set.
    steps, baseline_steps : int
        SVI and baseline training steps.
    nuts_warmup, nuts_samples : int
        NUTS run (2 chains); skipped when ``nuts_samples`` is 0.
    take : bool
        Also time the take model's SVI fit (its default schedule, ``TAKE_STEPS`` steps, 400 draws).

    Returns
    -------
    dict
        Seconds: ``svi_wall``, ``svi_compile`` (as the package reports it),
        ``svi_jax_compile`` (every JAX compile during the fit) and
        ``svi_compiles`` (their number), ``take_wall`` and ``take_jax_compile`` (the take
        model's SVI fit), ``baseline_wall``, ``nuts_wall`` and
        the NUTS diagnostics; ``cache_dir`` is JAX's persistent cache (None: off).
    """
    import warnings

    warnings.filterwarnings("ignore")
    from bayes_sfc.jaxconfig import configure

    configure()
    import jax

    from bayes_sfc.features.featureset import load_features
    from bayes_sfc.inference.fit import fit_generators
    from bayes_sfc.models.baseline import fit_baseline
    from bayes_sfc.models.data import build_data

    clock = CompileClock()
    d = build_data(load_features(features))
    jax.numpy.zeros(1).block_until_ready()                 # JAX runtime up before any timing
    out = {"cache_dir": jax.config.jax_compilation_cache_dir, "steps": steps, "baseline_steps": baseline_steps}
    with clock:
        t = time.perf_counter()
        post, _ = fit_generators(d, key=jax.random.PRNGKey(seed), steps=steps)
        out["svi_wall"] = time.perf_counter() - t
    out.update(svi_compile=post.inference["timing"]["compile_s"], svi_run=post.inference["timing"]["run_s"],
               svi_jax_compile=clock.seconds, svi_compiles=clock.compiles)
    with clock:
        t = time.perf_counter()
        b = fit_baseline(d, key=jax.random.PRNGKey(seed + 1), steps=baseline_steps)
        out["baseline_wall"] = time.perf_counter() - t
    out.update(baseline_compile=b.info.get("compile_s"), baseline_jax_compile=clock.seconds)
    t = time.perf_counter()
    fit_baseline(d, key=jax.random.PRNGKey(seed + 4), steps=baseline_steps)     # again, its programs compiled
    out["baseline_refit_wall"] = time.perf_counter() - t
    if take:
        from bayes_sfc.inference.take_fit import fit_take
        from bayes_sfc.models.take_data import build_take_data

        td = build_take_data(load_features(features))
        with clock:
            t = time.perf_counter()
            fit_take(td, key=jax.random.PRNGKey(seed + 2))            # its own schedule (TAKE_STEPS)
            out["take_wall"] = time.perf_counter() - t
        out["take_jax_compile"] = clock.seconds
        # a second fit of the same shapes (another key): the process's compiled step loop serves it, as it
        # serves every fold after the first of `report generators` (the folds padded to one shape)
        t = time.perf_counter()
        fit_take(td, key=jax.random.PRNGKey(seed + 3))
        out["take_refit_wall"] = time.perf_counter() - t
    if nuts_samples > 0:
        with clock:
            t = time.perf_counter()
            post, _ = fit_generators(d, key=jax.random.PRNGKey(seed), method="nuts", num_warmup=nuts_warmup,
                                     num_samples=nuts_samples)
            out["nuts_wall"] = time.perf_counter() - t
        out.update(nuts_jax_compile=clock.seconds, nuts_settings=post.inference["settings"],
                   nuts_diagnostics=post.inference["diagnostics"])
    return out


def fit_timings_subprocess(features: str, *, cache: bool = False, **kw) -> dict:
    """:func:`fit_timings` in a fresh Python process, with JAX's persistent cache off unless ``cache``."""
    env = dict(os.environ)
    if not cache:
        env["BAYES_SFC_JAX_CACHE"] = "0"
        env.pop("JAX_COMPILATION_CACHE_DIR", None)
    r = subprocess.run([sys.executable, __file__, "--child", json.dumps({"features": features, **kw})],
                       env=env, capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"benchmark child failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--features", default=None)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--nuts-warmup", type=int, default=100)
    ap.add_argument("--nuts-samples", type=int, default=100)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(fit_timings(**json.loads(args.child))))
        return 0
    feats = features_dir(args.features)
    cold = fit_timings_subprocess(feats, steps=args.steps, baseline_steps=3000, nuts_warmup=args.nuts_warmup,
                                  nuts_samples=args.nuts_samples)
    # the first process with the persistent cache on fills it (if an earlier run has not); the second is served
    fit_timings_subprocess(feats, cache=True, steps=args.steps, baseline_steps=3000)
    warm = fit_timings_subprocess(feats, cache=True, steps=args.steps, baseline_steps=3000)
    nd = cold.get("nuts_diagnostics")
    from bayes_sfc.inference.take_fit import TAKE_STEPS

    print(f"features: {feats}; SVI {args.steps} steps (take model {TAKE_STEPS}); baseline 3000 steps")
    print(f"cold compile (no persistent cache)   : {cold['svi_compile']:.2f} s = "
          f"{cold['svi_compile'] / cold['svi_wall']:.0%} of the SVI fit; all JAX compiles "
          f"{cold['svi_jax_compile']:.2f} s = {cold['svi_jax_compile'] / cold['svi_wall']:.0%} ({cold['svi_compiles']} compiles)")
    print(f"SVI fit / baseline fit, cold process : {cold['svi_wall'] / cold['baseline_wall']:.2f}")
    print(f"SVI fit / baseline fit, warm cache   : {warm['svi_wall'] / warm['baseline_wall']:.2f}")
    print(f"take-model SVI fit / baseline fit    : {cold['take_wall'] / cold['baseline_wall']:.2f} cold process, "
          f"{warm['take_wall'] / warm['baseline_wall']:.2f} warm cache (JAX compiles {cold['take_jax_compile']:.1f} s "
          f"= {cold['take_jax_compile'] / cold['take_wall']:.0%} of it cold)")
    print(f"take-model refit / baseline refit    : {cold['take_refit_wall'] / cold['baseline_refit_wall']:.2f} "
          f"(a second fit in the process, its programs compiled; issue 10 asks for <= 2)")
    print(f"compile cold / warm cache            : {cold['svi_compile'] / warm['svi_compile']:.1f}")
    if nd is not None:
        print(f"NUTS ({args.nuts_warmup}+{args.nuts_samples} x 2 chains) / SVI fit : {cold['nuts_wall'] / cold['svi_wall']:.1f}  "
              f"(worst predictive r-hat {nd['predictive_rhat_max']:.3f}, "
              f"{nd['fraction_at_max_tree_depth']:.0%} of steps at max tree depth)")
    print(f"(context: SVI {cold['svi_wall']:.1f} s, take SVI {cold['take_wall']:.1f} s (refit {cold['take_refit_wall']:.1f} s), "
          f"baseline {cold['baseline_wall']:.1f} s (refit {cold['baseline_refit_wall']:.1f} s)"
          + (f", NUTS {cold['nuts_wall']:.1f} s)" if nd is not None else ")"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
