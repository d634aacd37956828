"""``bayes-sfc demo``: embedded corpus → features → figures (later: fit, convert)."""

from __future__ import annotations

import argparse
import time
import warnings

from ..errors import InputError
from .options import add_deprecated_alias, add_force, add_number, add_quiet, add_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="bayes_sfc_demo", metavar="DIR", help="output folder (default bayes_sfc_demo)")
    p.add_argument("--corpus", default=None, metavar="CORPUS",
                   help="use this corpus instead of the embedded one (same syntax as extract)")
    p.add_argument("--hold-out", default="s11", metavar="SENTENCE",
                   help="sentence left out of training and converted (default s11)")
    add_deprecated_alias(p, "demo", "--held-out", "--hold-out")         # until the next release
    p.add_argument("--styles", default="doubtful,scandalized", help="styles to convert to (default doubtful,scandalized)")
    add_number(p, "demo", "--samples", default=5, help="variants per style (default 5)")
    p.add_argument("--no-motion", action="store_true", help="acoustic features only (faster; no motion, no preview)")
    add_seed(p)
    add_force(p)
    add_quiet(p)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..features.extract import extract_all
    from ..features.featureset import save_features
    from ..features.summary import summary_text
    from ..io import atomic_write_text
    from ..sources import open_corpus

    out = _output_folder(args)
    t0 = time.perf_counter()
    spec = args.corpus or f"synthetic:{args.seed}"
    print(f"[1/5] corpus {spec}")
    corpus = open_corpus(spec, progress=not args.quiet)
    print(f"      {corpus}")
    print("[2/5] extracting features")
    fs = extract_all(corpus, visual=not args.no_motion, progress=not args.quiet)
    save_features(fs, out / "features", force=True)
    text = summary_text(fs)
    atomic_write_text(out / "summary.txt", text + "\n")
    print(text)
    train = [k for k, u in enumerate(fs.utterances) if u["sentence"] != args.hold_out]
    if len(train) == len(fs.utterances):
        raise InputError(None, f"held-out sentence {args.hold_out!r} is not in the corpus")
    print(f"[3/5] fitting the Bayesian generators (SVI), GV posterior and baseline on {len(train)} takes "
          f"(sentence {args.hold_out} held out)")
    model = _fit(fs, train, args, out)
    print(f"[4/5] converting the held-out neutral take of {args.hold_out} ({args.samples} variants per style)")
    src = next(u for u in corpus if u.sentence == args.hold_out and u.style == corpus.neutral_style)
    styles = [s.strip() for s in args.styles.split(",") if s.strip()]
    _convert_styles(model, src, styles, args, out)
    print("[5/5] figures" + ("" if args.no_motion else " and a preview video"))
    figs = _figures(fs, model, args, out)
    if not args.no_motion and src.motion is not None:
        figs += _preview(src, styles, out)
    for f in figs:
        print(f"      {f}")
    print(f"done in {time.perf_counter() - t0:.1f} s; outputs in {out}/")
    return 0


def _output_folder(args):
    """The demo's output folder, made (InputError if it is a file, or exists non-empty without --force)."""
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..io import check_output

    out = check_output(args.out, force=True, what="demo output folder")    # empty name, below a file ...
    if out.exists() and not out.is_dir():
        raise InputError(out, "is not a folder; --out names the demo output folder")
    if out.exists() and any(out.iterdir()) and not args.force:
        raise InputError(out, "demo output folder exists and is not empty; pass --force to overwrite it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(out, f"cannot create the demo output folder ({e.strerror or e})") from None
    return out


def _fit(fs, train, args, out):
    """The demo's model, fitted on ``train`` and saved in ``out/model``; its summary and warnings printed."""
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..inference.fit import DiagnosticsWarning, FitConfig, fit_model
    from ..models.store import save_model
    from .fit import summary

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DiagnosticsWarning)
        # the take model by its own default schedule (TAKE_STEPS; `report generators` fits the embedded corpus so too)
        if args.no_motion:
            fit = FitConfig(steps=6000)
        else:   # 7 feature groups: fewer steps and GV draws keep the demo within a few minutes
            fit = FitConfig(steps=4000, baseline_steps=1000, gv_warmup=200, gv_samples=200)
        model = fit_model(fs, seed=args.seed, fit=fit, utterances=train, progress=not args.quiet,
                          features_path=(out / "features").resolve())
    save_model(model, out / "model", force=True)
    print(summary(model))
    for w in caught:
        if issubclass(w.category, DiagnosticsWarning):
            print(f"WARNING: {w.message}")
    return model


def _convert_styles(model, src, styles, args, out) -> None:
    """``args.samples`` variants of the held-out neutral take ``src`` in each style, in ``out/convert_STYLE``."""
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    import numpy as np

    from ..synthesis.convert import convert

    for style in styles:
        res = convert(model, wav=src.audio, textgrid=src.textgrid, motion=src.motion, style=style,
                      samples=args.samples, seed=args.seed, actor=src.actor, out=out / f"convert_{style}", force=True,
                      model_path=(out / "model").resolve())
        rms = [v["measured"]["f0_rms_diff_st"] for v in res.manifest["variants"]]
        print(f"      {style}: {len(rms)} variants in {res.out}/, output f0 off target by "
              f"{np.mean(rms):.2f} st RMS on average")


def _figures(fs, model, args, out) -> list:
    """f0 by style and length, and the posterior bands of each acoustic group (paths written)."""
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..io import save_figure
    from ..plots import posterior_bands, style_f0_by_length
    from ..seeds import subkeys

    band_key = subkeys(args.seed, ("figures",))["figures"]      # its own subkey of the demo's seed

    figs = [save_figure(style_f0_by_length(fs), out / "f0_by_style_and_length.png")]
    actor = fs.actors[0]
    for group in ("melody", "rhythm", "energy"):
        figs.append(save_figure(posterior_bands(model.generators, n_syllables=10, actor=actor, group=group,
                                                key=band_key),
                                out / f"posterior_{group}_10_syllables.png"))
    return figs


def _preview(src, styles, out) -> list:
    """A preview video and a still of its frames: the neutral input beside variant 1 of each style."""
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    import matplotlib.pyplot as plt
    import numpy as np

    from ..io import save_figure
    from ..render.video import render_frames, render_video

    motions = [src.motion] + [out / f"convert_{s}" / "variant_01.csv" for s in styles]
    titles = ["neutral input"] + [f"{s} variant 1" for s in styles]
    render_video(motions, out / "preview.mp4", audio=out / f"convert_{styles[0]}" / "variant_01.wav", titles=titles)
    frames = render_frames(motions, [0.6, 1.2, 1.8, 2.4], width=200, titles=titles, show_time=True)
    fig = plt.figure(figsize=(frames[0].shape[1] / 100, len(frames) * frames[0].shape[0] / 100), dpi=100)
    fig.figimage(np.concatenate(frames, axis=0), 0, 0)
    return [out / "preview.mp4", save_figure(fig, out / "preview_frames.png", dpi=100)]
