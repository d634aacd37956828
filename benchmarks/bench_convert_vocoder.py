"""Whole conversions through WORLD (voice quality rendered) vs PSOLA, as a ratio measured in one run.

Prints the seconds of ``convert`` of 5 variants of a ~3 s neutral line with
``--vocoder world`` (the variants' voice quality rendered: WORLD analysis, the
copy whose HNR the changes start from, the tilt solved per nucleus, synthesis,
measurement of the written audio) and with ``--vocoder psola``, best of
``--repeat`` interleaved rounds after one warm-up each, and their ratio.  Unlike
``bench_vocoder.py`` (the resynthesis alone) this is what a user waits for.

The line is the EmoDB neutral take closest to 3 s (``../shared/data/emodb``);
the model is ``--model`` (fitted with voice quality) or one fitted here on
EmoDB with voice quality and ``--take-steps`` steps (a short fit: its speed,
not its quality, is what is timed).  Without EmoDB nothing is measured.

Usage::

    python benchmarks/bench_convert_vocoder.py [--model MODEL] [--take-steps 200] [--repeat 3] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from bench_convert import neutral_take, take_files
from bench_extraction import interleaved_best


def _model(args, corpus):
    from bayes_sfc.features.extract import extract_features
    from bayes_sfc.inference.fit import FitConfig, fit_model
    from bayes_sfc.models.store import load_model

    if args.model:
        return load_model(args.model)
    fs = extract_features(corpus, voice_quality=True, hash_files=False)
    return fit_model(fs, seed=args.seed, fit=FitConfig(steps=args.take_steps, take_steps=args.take_steps,
                                                       num_draws=100, baseline_steps=args.take_steps,
                                                       gv_warmup=50, gv_samples=50))


def vocoder_convert_timings(model, wav, textgrid, *, style: str, actor: str, samples: int = 5, seed: int = 0,
                            repeat: int = 3) -> dict:
    """Best-of-``repeat`` seconds of ``convert`` (no figure) with each vocoder, interleaved, after a warm-up."""
    from bayes_sfc.synthesis.convert import convert

    with tempfile.TemporaryDirectory() as d:
        n = iter(range(10 ** 6))

        def run(vocoder):
            return convert(model, wav=wav, textgrid=textgrid, style=style, out=Path(d) / f"o{next(n)}",
                           samples=samples, seed=seed, actor=actor, plot=False, vocoder=vocoder)

        rendered = run("world").manifest["voice_quality"]
        run("psola")
        t = interleaved_best({"world": lambda: run("world"), "psola": lambda: run("psola")}, repeat)
    return {**t, "world_over_psola": t["world"] / t["psola"], "voice_quality": rendered}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None, help="a model fitted with voice quality (default: fit one here)")
    ap.add_argument("--take-steps", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--samples", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    emodb = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "emodb"
    if not emodb.is_dir():
        print(f"EmoDB is absent ({emodb}): nothing measured")
        return 0
    from bayes_sfc.sources import open_corpus

    corpus = open_corpus(f"emodb:{emodb}")
    model = _model(args, corpus)
    if getattr(model, "take_voice", None) is None:
        print("the model has no voice-quality take model: WORLD would render no voice quality")
        return 2
    take = neutral_take(corpus)
    with tempfile.TemporaryDirectory() as d:
        wav, tg = take_files(take, d)
        style = next(s for s in model.generators.styles if s != corpus.neutral_style)
        actor = take.actor if take.actor in model.generators.actors else None
        r = vocoder_convert_timings(model, wav, tg, style=style, actor=actor, samples=args.samples, seed=args.seed,
                                    repeat=args.repeat)
    print(f"convert of {args.samples} variants of {take.id} ({style}): WORLD with voice quality {r['world']:.2f} s, "
          f"PSOLA {r['psola']:.2f} s, WORLD/PSOLA = {r['world_over_psola']:.2f} "
          f"(voice quality rendered: {r['voice_quality'].get('rendered')})")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1, default=str) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
