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
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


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
    import jax.numpy as jnp
    import numpy as np

    from bayes_sfc.corpus.resolve import open_corpus
    from bayes_sfc.features.acoustic import AcousticSettings, measure_pitch
    from bayes_sfc.models.baseline import baseline_predict
    from bayes_sfc.models.posterior import predict_contours
    from bayes_sfc.synthesis import convert as cv
    from bayes_sfc.synthesis.durations import plan_durations
    from bayes_sfc.synthesis.psola import resynthesise, sound
    from bayes_sfc.synthesis.variants import sample_variants

    corpus = open_corpus(f"synthetic:{args.seed}")
    neutral = [u for u in corpus if u.style == corpus.neutral_style]
    from bayes_sfc.corpus.audio import audio_duration

    take = min(neutral, key=lambda u: abs(audio_duration(u.audio) - 3.0))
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

    # ---------------------------------------------------------------- (a) conversion vs its Praat calls
    wav, tg = take.audio, take.textgrid
    with tempfile.TemporaryDirectory() as d:
        outs = iter(range(10 ** 6))

        def run_convert(plot: bool):
            cv.convert(model, wav=wav, textgrid=tg, style=style, out=Path(d) / f"o{next(outs)}", samples=5,
                       seed=args.seed, actor=actor, plot=plot)

        run_convert(True)                                  # warm-up: JIT of the prediction, imports, matplotlib
        t_conv_plot = _best(lambda: run_convert(True), args.repeat)
        t_conv = _best(lambda: run_convert(False), args.repeat)

    # the same Praat calls with the same inputs, prepared outside the timing
    inp = cv.load_neutral(wav, tg)
    st = AcousticSettings()
    variants = sample_variants(model, inp.utt.n_syllables, style=style, actor=actor, n_variants=5, seed=args.seed)
    acs = model.meta.get("acoustic_settings", {})
    jobs = []
    for v in variants:
        timing = plan_durations(inp.utt, v.contours["rhythm"][:, 0], model.meta.get("phone_means_s", {}),
                                total=inp.duration, r=acs.get("r", 0.6), D=acs.get("D", 0.19))
        pt, hz = cv._pitch_points(inp, v.contours["melody"])
        jobs.append((timing, pt, hz, cv._praat_seed(args.seed, v.index)))
    outs_y = [resynthesise(inp.samples, inp.sr, pitch_t=pt, pitch_hz=hz, warp=tm.warp, floor=inp.pitch_range[0],
                           ceiling=inp.pitch_range[1], praat_seed=ps) for tm, pt, hz, ps in jobs]
    snd_in = sound(inp.samples, inp.sr)

    def praat_calls():
        measure_pitch(snd_in, floor=st.first_pass_floor, ceiling=st.first_pass_ceiling)
        measure_pitch(snd_in, floor=inp.pitch_range[0], ceiling=inp.pitch_range[1])
        for (tm, pt, hz, ps), y in zip(jobs, outs_y):
            resynthesise(inp.samples, inp.sr, pitch_t=pt, pitch_hz=hz, warp=tm.warp, floor=inp.pitch_range[0],
                         ceiling=inp.pitch_range[1], praat_seed=ps)
            measure_pitch(sound(y, inp.sr), floor=inp.pitch_range[0], ceiling=inp.pitch_range[1])

    def psola_only():
        for tm, pt, hz, ps in jobs:
            resynthesise(inp.samples, inp.sr, pitch_t=pt, pitch_hz=hz, warp=tm.warp, floor=inp.pitch_range[0],
                         ceiling=inp.pitch_range[1], praat_seed=ps)

    t_praat = _best(praat_calls, args.repeat)
    t_psola = _best(psola_only, args.repeat)

    # ---------------------------------------------------------------- (b) contour draws
    jnp.zeros(1).block_until_ready()                       # JAX runtime up before any timing
    key = jax.random.PRNGKey(args.seed)

    def draws(n):
        ds = predict_contours(post, n, actor=None, style=style, key=key, num_draws=1000)
        return ds

    t = time.perf_counter()
    draws(20)
    t_first20 = time.perf_counter() - t
    t_warm20 = _best(lambda: draws(20), args.repeat)
    t = time.perf_counter()
    draws(5)
    t_first5 = time.perf_counter() - t
    t_warm5 = _best(lambda: draws(5), args.repeat)
    t_base = None
    if model.baseline is not None and take.actor in post.actors:
        baseline_predict(model.baseline, 20, take.actor, style)      # warm-up
        t_base = _best(lambda: baseline_predict(model.baseline, 20, take.actor, style), args.repeat)

    print(f"line: {take.id}, {inp.duration:.2f} s, {inp.utt.n_syllables} syllables; style {style}, "
          f"actor {actor}; model {'loaded from ' + args.model if args.model else f'fitted here ({args.steps} steps, {t_fit:.0f} s)'}")
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; compilation cache: "
          f"{settings().get('compilation_cache', 'off')}")
    print()
    print("(a) 5 variants of a ~3 s line")
    print(f"  convert / its Praat calls (2 input pitch passes + 5 x (overlap-add + pitch pass)): "
          f"{t_conv / t_praat:.2f}  (convert {t_conv * 1e3:.0f} ms, Praat {t_praat * 1e3:.0f} ms, "
          f"of which overlap-add {t_psola * 1e3:.0f} ms)")
    print(f"  convert with the variants figure / its Praat calls:                               "
          f"{t_conv_plot / t_praat:.2f}  ({t_conv_plot * 1e3:.0f} ms)")
    print(f"  real-time factor (convert / (5 x audio)):                                         "
          f"{t_conv / (5 * inp.duration):.3f}")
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
