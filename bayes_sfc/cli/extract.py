"""``bayes-sfc extract CORPUS --out FEATURES``."""

from __future__ import annotations

import argparse
import time

from .options import add_force, add_inventory, add_quiet


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("corpus", metavar="CORPUS", help="emodb:DIR | mfa-svg:DIR | synthetic[:SEED] | DIR with a manifest")
    p.add_argument("--out", required=True, metavar="FEATURES", help="output feature-set folder")
    p.add_argument("--phone-means", choices=("all", "neutral"), default="all",
                   help="takes whose phone durations define the expected syllable duration (default all)")
    p.add_argument("--visual", action="store_true",
                   help="also extract visual features (differential motion, NMF, blinks) from the motion files")
    p.add_argument("--voice-quality", action="store_true",
                   help="also measure voice quality per nucleus (spectral tilt, H1-H2, HNR, F1-F3)")
    p.add_argument("--channel-map", default="auto", help="channel map of the motion files (auto, arkit, facegood, or a JSON file)")
    add_inventory(p)
    add_force(p)
    add_quiet(p)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..features.acoustic import AcousticSettings
    from ..features.extract import extract_all
    from ..features.featureset import save_features
    from ..features.summary import summary_text
    from ..io import check_output
    from ..sources import open_corpus

    out = check_output(args.out, force=args.force)
    t0 = time.perf_counter()
    corpus = open_corpus(args.corpus, progress=not args.quiet, inventory=args.inventory)
    fs = extract_all(corpus, settings=AcousticSettings(phone_means=args.phone_means), visual=args.visual,
                     channel_map=args.channel_map, progress=not args.quiet, voice_quality=args.voice_quality)
    save_features(fs, out, force=args.force)
    print(summary_text(fs))
    print(f"wrote {out} in {time.perf_counter() - t0:.1f} s")
    return 0
