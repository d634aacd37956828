"""``bayes-sfc demo``: embedded corpus → features → figures (later: fit, convert)."""

from __future__ import annotations

import argparse

from .options import add_force, add_quiet, add_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="bayes_sfc_demo", metavar="DIR", help="output folder (default bayes_sfc_demo)")
    p.add_argument("--corpus", default=None, metavar="CORPUS",
                   help="use this corpus instead of the embedded one (same syntax as extract)")
    add_seed(p)
    add_force(p)
    add_quiet(p)


def run(args) -> int:
    import time
    from pathlib import Path

    from ..corpus.resolve import open_corpus
    from ..errors import InputError
    from ..features.extract import extract_features
    from ..features.featureset import save_features
    from ..features.summary import summary_text
    from ..io import atomic_write_text
    from ..plots import save_figure, style_f0_by_length

    out = Path(args.out)
    if out.exists() and any(out.iterdir()) and not args.force:
        raise InputError(out, "demo output folder exists and is not empty; pass --force to overwrite it")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    spec = args.corpus or f"synthetic:{args.seed}"
    print(f"[1/3] corpus {spec}")
    corpus = open_corpus(spec, progress=not args.quiet)
    print(f"      {corpus}")
    print("[2/4] extracting features")
    fs = extract_features(corpus, progress=not args.quiet)
    save_features(fs, out / "features", force=True)
    text = summary_text(fs)
    atomic_write_text(out / "summary.txt", text + "\n")
    print(text)
    print("[3/4] fitting the Bayesian generators (SVI), GV posterior and baseline")
    import warnings

    from ..inference.fit import DiagnosticsWarning, fit_model
    from ..models.store import save_model
    from .fit import summary

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DiagnosticsWarning)
        model = fit_model(fs, seed=args.seed, progress=not args.quiet, features_path=(out / "features").resolve())
    save_model(model, out / "model", force=True)
    print(summary(model))
    for w in caught:
        if issubclass(w.category, DiagnosticsWarning):
            print(f"WARNING: {w.message}")
    print("[4/4] figures")
    import jax

    from ..plots import posterior_bands

    figs = [save_figure(style_f0_by_length(fs), out / "f0_by_style_and_length.png")]
    actor = fs.actors[0]
    for group in ("melody", "rhythm", "energy"):
        figs.append(save_figure(posterior_bands(model.generators, n_syllables=10, actor=actor, group=group,
                                                key=jax.random.PRNGKey(args.seed)),
                                out / f"posterior_{group}_10_syllables.png"))
    for f in figs:
        print(f"      {f}")
    print(f"done in {time.perf_counter() - t0:.1f} s; outputs in {out}/")
    return 0
