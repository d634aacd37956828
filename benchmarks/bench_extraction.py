"""Feature extraction speed over the EmoDB set, as ratios measured in one run.

Prints
- extraction time / total audio duration (real-time factor), and
- extraction time / time of the bare Praat calls (one ``To Pitch (ac)`` and one
  ``To Intensity`` per take, audio already in memory) on the same takes.

Usage: ``python benchmarks/bench_extraction.py [EMODB_DIR] [--repeat N]``
(default ``../shared/data/emodb``).  Seconds are printed for context only; the
ratios are the figures to compare across machines.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("emodb", nargs="?", default=str(ROOT.parent / "shared" / "data" / "emodb"))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if not Path(args.emodb).is_dir():
        print(f"skipped: {args.emodb} not found", file=sys.stderr)
        return 0

    import parselmouth
    from parselmouth.praat import call

    from bayes_sfc.corpus.audio import load_audio
    from bayes_sfc.corpus.emodb import read_emodb
    from bayes_sfc.features.extract import extract_features

    t = time.perf_counter()
    corpus = read_emodb(args.emodb)
    t_read = time.perf_counter() - t
    sounds = []
    for u in corpus:
        y, sr = load_audio(u.audio)
        sounds.append(parselmouth.Sound(y, sampling_frequency=sr))
    audio_s = sum(s.duration for s in sounds)

    def praat_only():
        for s in sounds:
            call(s, "To Pitch (ac)", 0.01, 75, 15, "no", 0.03, 0.45, 0.01, 0.35, 0.14, 600)
            call(s, "To Intensity", 75, 0.0, "yes")

    def extraction():
        extract_features(corpus, hash_files=False)

    best = {}
    for name, fn in (("praat", praat_only), ("extract", extraction)):
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
        best[name] = min(times)
    print(f"EmoDB: {len(corpus)} takes, {audio_s:.1f} s of audio; corpus reading {t_read:.2f} s")
    print(f"extraction / audio duration     : {best['extract'] / audio_s:8.4f}  (real-time factor)")
    print(f"extraction / bare Praat calls   : {best['extract'] / best['praat']:8.2f}")
    print(f"reading labels / bare Praat     : {t_read / best['praat']:8.2f}")
    print(f"(context: extraction {best['extract']:.2f} s, Praat calls {best['praat']:.2f} s, best of {args.repeat})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
