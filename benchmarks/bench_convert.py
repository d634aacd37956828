"""Conversion and contour-drawing speed, as ratios measured in one run.

Prints
(a) ``convert`` of 5 variants of a ~3 s line (the embedded corpus's neutral take
    closest to 3 s) / the time of the Praat calls those 5 variants make, the
    same calls timed alone with the same inputs: the input's two pitch passes,
    then per variant the overlap-add resynthesis
    (:func:`bayes_sfc.synthesis.psola.resynthesise`) and the pitch pass on its
    output.  Shown with and without the variants figure.
(b) 1 000 contour draws for a 20-syllable line
    (:func:`bayes_sfc.models.posterior.predict_contours`, warm) / 1 000 draws
    for a 5-syllable line, / one baseline prediction
    (:func:`bayes_sfc.models.baseline.baseline_predict`) of the 20-syllable
    line, and the first call (compile included) / a warm call.

Usage::

    python benchmarks/bench_convert.py [--model MODEL] [--steps 1500] [--repeat 5]

Without ``--model`` a model is fitted on the embedded corpus (generated and
cached on first use) with ``--steps`` SVI steps.  Seconds are printed for
context only; the ratios are the figures to compare across machines.
:func:`convert_timings` and :func:`draw_timings` are also used by ``bench_all.py``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

from bench_extraction import best_of, interleaved_best


def neutral_take(corpus, seconds: float = 3.0):
    """The corpus's neutral take whose audio lasts closest to ``seconds``."""
    from bayes_sfc.corpus.audio import audio_duration

    neutral = [u for u in corpus if u.style == corpus.neutral_style]
    return min(neutral, key=lambda u: abs(audio_duration(u.audio) - seconds))


def take_files(take, folder) -> tuple[Path, Path]:
    """(wav, TextGrid) of a take; takes aligned otherwise (EmoDB label files) get one written into ``folder``."""
    if take.textgrid is not None and Path(take.textgrid).suffix.lower() == ".textgrid":
        return Path(take.audio), Path(take.textgrid)
    from bayes_sfc.corpus.export import write_utterance_textgrid

    return Path(take.audio), write_utterance_textgrid(take, Path(folder) / f"{take.id}.TextGrid")


def convert_timings(model, wav, textgrid, *, style: str, actor: str | None = None, seed: int = 0,
                    samples: int = 5, repeat: int = 5) -> dict:
    """Time :func:`~bayes_sfc.synthesis.convert.convert` against the Praat calls it makes.

    Returns
    -------
    dict
        Seconds, best of ``repeat`` interleaved rounds after one warm-up call: ``convert`` (no
        figure), ``convert_plot`` (with the variants figure), ``praat`` (the
        input's 2 pitch passes + ``samples`` × (overlap-add + pitch pass on the
        output), same inputs), ``psola`` (the overlap-adds alone); and the
        input's ``duration_s`` and ``n_syllables``.
    """
    from bayes_sfc.features.acoustic import AcousticSettings, measure_pitch
    from bayes_sfc.synthesis import convert as cv
    from bayes_sfc.synthesis.durations import plan_durations
    from bayes_sfc.synthesis.psola import resynthesise, sound
    from bayes_sfc.synthesis.variants import sample_variants

    # the same Praat calls with the same inputs, prepared outside the timing
    inp = cv.load_neutral(wav, textgrid)
    st = AcousticSettings()
    variants = sample_variants(model, inp.utt.n_syllables, style=style, actor=actor, n_variants=samples, seed=seed)
    acs = model.meta.get("acoustic_settings", {})
    jobs = []
    for v in variants:
        timing = plan_durations(inp.utt, v.contours["rhythm"][:, 0], model.meta.get("phone_means_s", {}),
                                total=inp.duration, r=acs.get("r", 0.6), D=acs.get("D", 0.19))
        pt, hz = cv._pitch_points(inp, v.contours["melody"])
        jobs.append((timing.warp, pt, hz, cv._praat_seed(seed, v.index)))
    lo, hi = inp.pitch_range

    def psola(job):
        w, pt, hz, ps = job
        return resynthesise(inp.samples, inp.sr, pitch_t=pt, pitch_hz=hz, warp=w, floor=lo, ceiling=hi, praat_seed=ps)

    outs_y = [psola(j) for j in jobs]
    snd_in = sound(inp.samples, inp.sr)

    def praat_calls():
        measure_pitch(snd_in, floor=st.first_pass_floor, ceiling=st.first_pass_ceiling)
        measure_pitch(snd_in, floor=lo, ceiling=hi)
        for j, y in zip(jobs, outs_y):
            psola(j)
            measure_pitch(sound(y, inp.sr), floor=lo, ceiling=hi)

    with tempfile.TemporaryDirectory() as d:
        outs = iter(range(10 ** 6))

        def run_convert(plot: bool):
            cv.convert(model, wav=wav, textgrid=textgrid, style=style, out=Path(d) / f"o{next(outs)}",
                       samples=samples, seed=seed, actor=actor, plot=plot)

        run_convert(True)                                  # warm-up: JIT of the prediction, imports, matplotlib
        out = interleaved_best({"convert": lambda: run_convert(False), "praat": praat_calls,
                                "convert_plot": lambda: run_convert(True),
                                "psola": lambda: [psola(j) for j in jobs]}, repeat)
    return {**out, "duration_s": inp.duration, "n_syllables": inp.utt.n_syllables}


def draw_timings(post, cases, *, style: str, actor: str | None = None, seed: int = 0, repeat: int = 5) -> dict:
    """First-call and warm seconds of ``predict_contours`` for each ``(n_syllables, num_draws)`` of ``cases``.

    Returns
    -------
    dict
        ``(n_syllables, num_draws) -> (first call, best of repeat)``; the first
        calls (compile included) run in turn, then the warm calls interleaved.
    """
    import jax

    from bayes_sfc.models.posterior import predict_contours

    jax.numpy.zeros(1).block_until_ready()                 # JAX runtime up before any timing
    key = jax.random.PRNGKey(seed)
    fns = {c: (lambda c=c: predict_contours(post, c[0], actor=actor, style=style, key=key, num_draws=c[1]))
           for c in cases}
    first = {c: best_of(fn, 1) for c, fn in fns.items()}
    warm = interleaved_best(fns, repeat)
    return {c: (first[c], warm[c]) for c in cases}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None, help="a saved model (default: fit one on the embedded corpus)")
    ap.add_argument("--steps", type=int, default=1500, help="SVI and baseline steps when fitting here")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from bayes_sfc.jaxconfig import configure, settings

    configure()
    import jax

    from bayes_sfc.models.baseline import baseline_predict
    from bayes_sfc.sources import open_corpus

    corpus = open_corpus(f"synthetic:{args.seed}")
    take = neutral_take(corpus)
    t_fit = None
    if args.model:
        from bayes_sfc.models.store import load_model

        model = load_model(args.model)
    else:
        from bayes_sfc.features.extract import extract_features
        from bayes_sfc.inference.fit import fit_model

        fs = extract_features(corpus, hash_files=False)
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = fit_model(fs, seed=args.seed, steps=args.steps, baseline_steps=args.steps, num_draws=400)
        t_fit = time.perf_counter() - t
    post = model.generators
    neutral_style = model.meta.get("neutral_style", "neutral")
    actor = take.actor if take.actor in post.actors else None
    style = next(s for s in post.styles if s != neutral_style)

    with tempfile.TemporaryDirectory() as d:
        wav, tg = take_files(take, d)
        c = convert_timings(model, wav, tg, style=style, actor=actor, seed=args.seed, repeat=args.repeat)
    dr = draw_timings(post, [(20, 1000), (5, 1000)], style=style, seed=args.seed, repeat=args.repeat)
    (t_first20, t_warm20), (t_first5, t_warm5) = dr[20, 1000], dr[5, 1000]
    t_base = None
    if model.baseline is not None and take.actor in post.actors:
        baseline_predict(model.baseline, 20, take.actor, style)      # warm-up
        t_base = best_of(lambda: baseline_predict(model.baseline, 20, take.actor, style), args.repeat)

    print(f"line: {take.id}, {c['duration_s']:.2f} s, {c['n_syllables']} syllables; style {style}, "
          f"actor {actor}; model {'loaded from ' + args.model if args.model else f'fitted here ({args.steps} steps, {t_fit:.0f} s)'}")
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; compilation cache: "
          f"{settings().get('compilation_cache', 'off')}")
    print()
    print("(a) 5 variants of a ~3 s line")
    print(f"  convert / its Praat calls (2 input pitch passes + 5 x (overlap-add + pitch pass)): "
          f"{c['convert'] / c['praat']:.2f}  (convert {c['convert'] * 1e3:.0f} ms, Praat {c['praat'] * 1e3:.0f} ms, "
          f"of which overlap-add {c['psola'] * 1e3:.0f} ms)")
    print(f"  convert with the variants figure / its Praat calls:                               "
          f"{c['convert_plot'] / c['praat']:.2f}  ({c['convert_plot'] * 1e3:.0f} ms)")
    print(f"  real-time factor (convert / (5 x audio)):                                         "
          f"{c['convert'] / (5 * c['duration_s']):.3f}")
    print()
    print("(b) 1000 contour draws (new speaker, style level), warm")
    print(f"  20 syllables / 5 syllables:                 {t_warm20 / t_warm5:.2f}  "
          f"({t_warm20 * 1e3:.1f} ms vs {t_warm5 * 1e3:.1f} ms)")
    if t_base is not None:
        print(f"  20 syllables / one baseline prediction:     {t_warm20 / t_base:.1f}  "
              f"(baseline {t_base * 1e3:.2f} ms for actor {take.actor})")
    print(f"  first call / warm call, 20 syllables:       {t_first20 / t_warm20:.1f}  "
          f"(first {t_first20 * 1e3:.0f} ms)")
    print(f"  first call / warm call, 5 syllables:        {t_first5 / t_warm5:.1f}  "
          f"(first {t_first5 * 1e3:.0f} ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
