"""Cold start of ``bayes-sfc convert --samples 5`` on a ~3 s line, in one run (issue 12, item 3).

Prints, each as a ratio to the Praat calls that 5 variants make (the input's
two pitch passes, then per variant the overlap-add resynthesis and the pitch
pass on its output, same inputs, timed alone in this process):

- **first process** (empty persistent compilation cache: a new machine);
- **cold process, warm cache**: ``processes`` − 1 further fresh processes, each
  with its own ``PYTHONHASHSEED`` (a traced program whose op order depended
  on the hash seed would miss the cache here) — the figure the ≤ 3 s target is
  about;
- **warm**: a second ``convert`` in one process (the variants figure included,
  as the CLI writes it);

and the persistent cache's hit rate over the warm-cache processes (JAX's own
hit / miss log lines, counted through ``BAYES_SFC_CACHE_STATS``), and
``bayes-sfc --help`` in a fresh process.  The cache used is a fresh temporary
folder (``BAYES_SFC_CACHE``), not the user's.

Usage::

    python benchmarks/bench_cold_start.py [--model MODEL] [--steps 1500] [--processes 5] [--repeat 3]

Without ``--model`` a model is fitted on the embedded corpus here.  Seconds are
printed for context; on a loaded machine compare the ratios.
:func:`cold_start_timings` is also used by ``bench_all.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_convert import convert_timings, neutral_take, take_files  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _env(**extra) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.update({k: str(v) for k, v in extra.items()})
    return env


def fresh_process(argv: list[str], *, cache: Path, stats: Path | None = None, hash_seed: int = 0) -> float:
    """Wall seconds of ``python -m bayes_sfc ARGV`` in a fresh process (cache folder ``cache``)."""
    env = _env(BAYES_SFC_CACHE=cache, PYTHONHASHSEED=hash_seed, MPLBACKEND="Agg")
    if stats is not None:
        env["BAYES_SFC_CACHE_STATS"] = str(stats)
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "bayes_sfc", *argv], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise RuntimeError(f"bayes-sfc {' '.join(argv[:1])} failed ({r.returncode}): {r.stderr.strip()[-500:]}")
    return wall


def cold_start_timings(model_dir, wav, textgrid, *, style: str, samples: int = 5, seed: int = 0,
                       processes: int = 5, repeat: int = 3, model=None) -> dict:
    """Fresh-process and warm ``convert`` seconds, the Praat calls' seconds and the cache hits.

    Returns
    -------
    dict
        ``first_process_s`` (empty cache), ``cold_s`` (list, one per further
        fresh process), ``warm_s`` (in-process, figure included),
        ``warm_noplot_s``, ``praat_s``, ``help_s`` (list of fresh ``--help``
        runs), ``cache`` (per process: hits, misses, missed modules; the
        entries in the cache folder after each process) and the line's
        ``duration_s`` / ``n_syllables``.
    """
    from bayes_sfc.models.store import load_model

    model = load_model(model_dir) if model is None else model
    out = {"cold_s": [], "cache": []}
    with tempfile.TemporaryDirectory(prefix="bayes_sfc_cold_") as d:
        d = Path(d)
        cache = d / "cache"
        for k in range(processes):
            argv = ["convert", "--model", str(model_dir), "--wav", str(wav), "--textgrid", str(textgrid),
                    "--attitude", style, "--samples", str(samples), "--seed", str(seed), "--out", str(d / f"o{k}"),
                    "--quiet"]
            stats = d / f"stats{k}.json"
            wall = fresh_process(argv, cache=cache, stats=stats, hash_seed=k + 1)
            st = json.loads(stats.read_text()) if stats.exists() else {"hits": 0, "misses": 0, "missed_modules": []}
            st["entries"] = len(list((cache / "jax").glob("*"))) if (cache / "jax").is_dir() else 0
            out["cache"].append(st)
            if k == 0:
                out["first_process_s"] = wall
            else:
                out["cold_s"].append(wall)
        out["help_s"] = [fresh_process(["--help"], cache=cache, hash_seed=k) for k in range(max(repeat, 3))]
    c = convert_timings(model, wav, textgrid, style=style, actor=None, seed=seed, samples=samples, repeat=repeat)
    out.update(warm_s=c["convert_plot"], warm_noplot_s=c["convert"], praat_s=c["praat"], psola_s=c["psola"],
               duration_s=c["duration_s"], n_syllables=c["n_syllables"])
    return out


def hit_rate(cache_stats: list[dict]) -> tuple[int, int]:
    """(hits, compile requests) over the processes after the first."""
    later = cache_stats[1:]
    hits = sum(s["hits"] for s in later)
    return hits, hits + sum(s["misses"] for s in later)


def report(t: dict) -> list[str]:
    """The lines this benchmark prints for timings ``t`` (:func:`cold_start_timings`)."""
    p = t["praat_s"]
    cold = statistics.median(t["cold_s"]) if t["cold_s"] else float("nan")
    hits, req = hit_rate(t["cache"])
    return [
        f"line {t['duration_s']:.2f} s, {t['n_syllables']} syllables; 5 variants; Praat calls {p * 1e3:.0f} ms "
        f"(overlap-add {t['psola_s'] * 1e3:.0f} ms)",
        f"  first process (empty cache) / Praat:      {t['first_process_s'] / p:6.1f}  ({t['first_process_s']:.2f} s)",
        f"  cold process, warm cache / Praat:         {cold / p:6.1f}  (median {cold:.2f} s over "
        f"{len(t['cold_s'])} processes: {', '.join(f'{x:.2f}' for x in t['cold_s'])} s)",
        f"  warm (in-process, with figure) / Praat:   {t['warm_s'] / p:6.1f}  ({t['warm_s']:.2f} s; "
        f"without figure {t['warm_noplot_s']:.2f} s)",
        f"  cold / warm:                              {cold / t['warm_s']:6.1f}",
        f"  persistent-cache hits over processes 2..{len(t['cache'])}: {hits}/{req}"
        + (f" ({100 * hits / req:.0f} %)" if req else " (no compile request)")
        + f"; cache entries after each process: {[s['entries'] for s in t['cache']]}",
        f"  bayes-sfc --help, fresh process:          median {statistics.median(t['help_s']):.3f} s "
        f"(best {min(t['help_s']):.3f} s)",
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default=None, help="a saved model (default: fit one on the embedded corpus)")
    ap.add_argument("--steps", type=int, default=1500, help="SVI steps when fitting here")
    ap.add_argument("--processes", type=int, default=5, help="fresh convert processes (default 5)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)

    from bayes_sfc.sources import open_corpus

    corpus = open_corpus(f"synthetic:{a.seed}")
    take = neutral_take(corpus)
    with tempfile.TemporaryDirectory() as d:
        model_dir = a.model
        if model_dir is None:
            from bayes_sfc.features.extract import extract_features
            from bayes_sfc.inference.fit import fit_model
            from bayes_sfc.models.store import save_model

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model = fit_model(extract_features(corpus, hash_files=False), seed=a.seed, steps=a.steps,
                                  baseline_steps=a.steps, num_draws=400)
            model_dir = save_model(model, Path(d) / "model")
        from bayes_sfc.models.store import load_model

        model = load_model(model_dir)
        style = next(s for s in model.generators.styles if s != model.meta.get("neutral_style", "neutral"))
        wav, tg = take_files(take, d)
        t = cold_start_timings(model_dir, wav, tg, style=style, seed=a.seed, processes=a.processes,
                               repeat=a.repeat, model=model)
    print(f"convert --samples 5 of {take.id} to {style}; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} CPUs")
    print("\n".join(report(t)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
