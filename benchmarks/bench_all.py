"""Every speed figure of the toolkit in one run, each a ratio to a baseline timed in the same run.

1. cold JIT compile of the SVI fit / the fit's wall time (a fresh process with
   JAX's persistent compilation cache off): the up-front compile the package
   reports, and every compile JAX logs during the fit;
2. SVI fit / deterministic-baseline fit (same data, same cold process);
3. short NUTS run / SVI fit (same cold process; settings printed);
4. ``convert`` of 5 variants / the Praat calls inside it (the input's pitch
   passes, then per variant the overlap-add resynthesis and the pitch pass on
   its output), same inputs, timed alone; a fresh ``bayes-sfc convert`` process
   (warm persistent cache, median of 4, and the first process with an empty
   cache) / the same Praat calls, and the cache hit rate over those processes
   (``bench_cold_start.py``);
5. contour draws of one line: 1000 draws / 1 draw and / 100 draws, warm, and the
   cost per draw at 1000 / at 1;
6. feature extraction / audio duration (real-time factor) and / the bare Praat
   ``To Pitch (ac)`` + ``To Intensity`` calls on the same takes.

Data: EmoDB (``../shared/data/emodb``) when present, else the embedded corpus;
the model for 4 and 5 is fitted here (``fit_model``, as ``bayes-sfc fit`` does) and
the line converted is the neutral take closest to 3 s.  Seconds are printed for
context; the ratios are the figures to compare across machines.

Usage::

    python benchmarks/bench_all.py [--quick] [--json PATH] [--corpus SPEC]
                                   [--steps N] [--nuts-warmup N] [--nuts-samples N] [--repeat N]

The default run takes about 4 minutes on 2 CPU cores, ``--quick`` (a shorter
NUTS run, fewer repeats, smaller GV fit) about 2.  ``make bench`` runs the default.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_cold_start import cold_start_timings, hit_rate  # noqa: E402
from bench_convert import convert_timings, draw_timings, neutral_take, take_files  # noqa: E402
from bench_extraction import EMODB, extraction_timings  # noqa: E402
from bench_fit import fit_timings_subprocess  # noqa: E402


def _options(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter NUTS run, fewer repeats (about 2 minutes)")
    ap.add_argument("--json", default=None, metavar="PATH", help="also write the ratios and seconds here")
    ap.add_argument("--corpus", default=None, help=f"corpus spec (default emodb:{EMODB} if present, else synthetic)")
    ap.add_argument("--steps", type=int, default=3000, help="SVI and baseline steps (default 3000, the package's)")
    ap.add_argument("--nuts-warmup", type=int, default=None, help="default 100 (--quick: 30)")
    ap.add_argument("--nuts-samples", type=int, default=None, help="default 100 (--quick: 30)")
    ap.add_argument("--repeat", type=int, default=None, help="best of N for the short timings (default 5, --quick: 2)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    nuts = 30 if a.quick else 100
    a.nuts_warmup = nuts if a.nuts_warmup is None else a.nuts_warmup
    a.nuts_samples = nuts if a.nuts_samples is None else a.nuts_samples
    a.repeat = (2 if a.quick else 5) if a.repeat is None else a.repeat
    a.gv_draws = 200 if a.quick else 500
    a.corpus = a.corpus or (f"emodb:{EMODB}" if EMODB.is_dir() else "synthetic")
    return a


def run(a: argparse.Namespace) -> tuple[list[tuple[str, str, float, str]], dict]:
    """Measure everything; returns the table rows (key, label, ratio, context) and the raw seconds."""
    from bayes_sfc.features.featureset import save_features
    from bayes_sfc.sources import open_corpus

    corpus = open_corpus(a.corpus)
    raw = {}

    def log(msg):
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    log(f"extraction of {len(corpus)} takes ({a.corpus})")
    ex, fs = extraction_timings(corpus, repeat=min(a.repeat, 3))
    raw["extraction"] = ex

    with tempfile.TemporaryDirectory() as tmp:
        feats = save_features(fs, Path(tmp) / "features")
        log(f"cold process: SVI {a.steps} steps, baseline {a.steps} steps, NUTS {a.nuts_warmup}+{a.nuts_samples}")
        f = fit_timings_subprocess(str(feats), steps=a.steps, baseline_steps=a.steps, nuts_warmup=a.nuts_warmup,
                                   nuts_samples=a.nuts_samples, seed=a.seed)
        raw["fit"] = f

        log("fit_model here (the model converted with)")
        from bayes_sfc.inference.fit import fit_model

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = time.perf_counter()
            model = fit_model(fs, seed=a.seed, steps=a.steps, baseline_steps=a.steps, gv_warmup=a.gv_draws,
                              gv_samples=a.gv_draws)
            raw["fit_model_s"] = time.perf_counter() - t
        raw["fit_model_svi_compile_s"] = model.generators.inference["timing"]["compile_s"]

        post = model.generators
        style = next(s for s in post.styles if s != fs.neutral_style)
        take = neutral_take(corpus)
        log(f"convert 5 variants of {take.id} to {style}")
        wav, tg = take_files(take, tmp)
        c = convert_timings(model, wav, tg, style=style, actor=None, seed=a.seed, repeat=a.repeat)
        raw["convert"] = c
        log("cold start: 5 fresh `bayes-sfc convert --samples 5` processes, fresh compilation cache")
        from bayes_sfc.models.store import save_model

        mdir = save_model(model, Path(tmp) / "model")
        cs = cold_start_timings(mdir, wav, tg, style=style, seed=a.seed, processes=5, repeat=min(a.repeat, 3),
                                model=model)
        raw["cold_start"] = cs

    log(f"contour draws, {c['n_syllables']} syllables")
    n = c["n_syllables"]
    dr = draw_timings(post, [(n, k) for k in (1, 100, 1000)], style=style, seed=a.seed, repeat=max(a.repeat, 5))
    draws = {k: dr[n, k] for k in (1, 100, 1000)}
    raw["draws"] = {k: {"first_s": fi, "warm_s": w} for k, (fi, w) in draws.items()}
    log("done")

    nd = f["nuts_diagnostics"]
    ns = f["nuts_settings"]
    w1, w100, w1000 = (draws[n][1] for n in (1, 100, 1000))
    rows = [
        ("svi_compile_share", "1  SVI up-front compile / SVI fit (cold)", f["svi_compile"] / f["svi_wall"],
         f"compile {f['svi_compile']:.1f} s of {f['svi_wall']:.1f} s; with a warm persistent cache "
         f"{raw['fit_model_svi_compile_s']:.1f} s"),
        ("svi_all_compiles_share", "1b all JAX compiles in the SVI fit / fit", f["svi_jax_compile"] / f["svi_wall"],
         f"{f['svi_jax_compile']:.1f} s over {f['svi_compiles']} XLA compilations"),
        ("svi_over_baseline", "2  SVI fit / baseline fit (cold process)", f["svi_wall"] / f["baseline_wall"],
         f"{f['svi_wall']:.1f} s vs {f['baseline_wall']:.1f} s, {a.steps} steps each"),
        ("nuts_over_svi", "3  NUTS / SVI fit (cold process)", f["nuts_wall"] / f["svi_wall"],
         f"{f['nuts_wall']:.1f} s; {ns['num_warmup']}+{ns['num_samples']} draws x {ns['num_chains']} chains, "
         f"tree depth <= {ns['max_tree_depth']}, {nd['fraction_at_max_tree_depth']:.0%} at max, "
         f"r-hat max {nd['predictive_rhat_max']:.2f}"),
        ("convert_over_praat", "4  convert 5 variants / its Praat calls", c["convert"] / c["praat"],
         f"{c['convert'] * 1e3:.0f} ms vs {c['praat'] * 1e3:.0f} ms (overlap-add {c['psola'] * 1e3:.0f} ms); "
         f"{c['duration_s']:.2f} s line, new speaker"),
        ("convert_plot_over_praat", "4b same, with the variants figure", c["convert_plot"] / c["praat"],
         f"{c['convert_plot'] * 1e3:.0f} ms"),
        ("convert_cold_over_praat", "4c fresh convert process (warm cache) / Praat", statistics.median(cs["cold_s"]) / cs["praat_s"],
         f"median {statistics.median(cs['cold_s']):.2f} s over {len(cs['cold_s'])} processes; first process "
         f"(empty cache) {cs['first_process_s']:.2f} s = {cs['first_process_s'] / cs['praat_s']:.1f} x Praat; "
         f"warm {cs['warm_s']:.2f} s = {cs['warm_s'] / cs['praat_s']:.1f} x Praat"),
        ("cache_hit_rate", "4d persistent-cache hit rate, processes 2-5", (lambda h, r: h / r if r else float("nan"))(*hit_rate(cs["cache"])),
         "{}/{} compile requests hit; bayes-sfc --help median {:.3f} s".format(*hit_rate(cs["cache"]),
                                                                             statistics.median(cs["help_s"]))),
        ("draws_1000_over_1", "5  1000 draws / 1 draw (warm)", w1000 / w1,
         f"{w1000 * 1e3:.1f} ms vs {w1 * 1e3:.2f} ms; {c['n_syllables']} syllables, new speaker"),
        ("draws_1000_over_100", "5b 1000 draws / 100 draws (warm)", w1000 / w100, f"100 draws {w100 * 1e3:.2f} ms"),
        ("per_draw_1000_over_1", "5c per-draw cost, 1000 draws / 1 draw", (w1000 / 1000) / w1,
         f"first call of 1000 draws {draws[1000][0] * 1e3:.0f} ms (compile)"),
        ("extraction_rtf", "6  extraction / audio duration (RTF)", ex["extract_s"] / ex["audio_s"],
         f"{ex['extract_s']:.2f} s for {ex['audio_s']:.0f} s of audio, {ex['n_takes']} takes"),
        ("extraction_over_praat", "6b extraction / bare Praat pitch+intensity", ex["extract_s"] / ex["praat_s"],
         f"Praat {ex['praat_s']:.2f} s"),
        ("extraction_over_own_pitch_passes", "6c extraction / its own 2 pitch passes",
         ex["extract_s"] / ex["praat_own_s"], f"Praat {ex['praat_own_s']:.2f} s"),
    ]
    raw["wall_s"] = time.perf_counter() - t0
    return rows, raw


def main(argv=None) -> int:
    a = _options(argv)
    from bayes_sfc.jaxconfig import configure

    configure()
    import jax

    rows, raw = run(a)
    w = max(len(r[1]) for r in rows)
    print(f"\ncorpus {a.corpus}; {'--quick; ' if a.quick else ''}jax {jax.__version__} on "
          f"{jax.devices()[0].platform}; best of {a.repeat}; total {raw['wall_s']:.0f} s")
    print(f"{'ratio':<{w}}  {'value':>8}  context")
    for _, label, value, ctx in rows:
        print(f"{label:<{w}}  {value:8.3g}  {ctx}")
    if a.json:
        out = {"settings": {k: v for k, v in vars(a).items() if k != "json"},
               "ratios": {key: value for key, _, value, _ in rows}, "seconds": raw}
        Path(a.json).write_text(json.dumps(out, indent=1, default=str) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
