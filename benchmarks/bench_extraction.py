"""Feature extraction speed over the EmoDB set, as ratios measured in one run.

Prints
- extraction time / total audio duration (real-time factor), and
- extraction time / time of the bare Praat calls (one ``To Pitch (ac)`` and one
  ``To Intensity`` per take, audio already in memory) on the same takes, and
- extraction time / the Praat calls extraction itself makes (two ``To Pitch (ac)``
  passes per take: the wide first pass for the actor's range, then the take's).

Usage: ``python benchmarks/bench_extraction.py [EMODB_DIR] [--repeat N]``
(default ``../shared/data/emodb``).  Seconds are printed for context only; the
ratios are the figures to compare across machines.  :func:`extraction_timings`
is also used by ``bench_all.py``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EMODB = ROOT.parent / "shared" / "data" / "emodb"


def best_of(fn, repeat: int) -> float:
    """Smallest wall time (s) of ``repeat`` calls of ``fn()``."""
    return interleaved_best({"fn": fn}, repeat)["fn"]


def interleaved_best(fns: dict, repeat: int) -> dict:
    """Smallest wall time (s) of each ``fns[name]()`` over ``repeat`` rounds that call them in turn.

    Interleaving puts a ratio's numerator and denominator under the same machine
    load, which matters on a shared machine.
    """
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(max(1, repeat)):
        for name, fn in fns.items():
            t = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t)
    return best


def extraction_timings(corpus, *, repeat: int = 3) -> tuple[dict, object]:
    """Time :func:`~bayes_sfc.features.extract.extract_features` against bare Praat calls.

    Parameters
    ----------
    corpus : Corpus
    repeat : int
        Each timing is the best of this many runs.

    Returns
    -------
    timings : dict
        ``n_takes``, ``audio_s`` (total audio), ``extract_s``, ``praat_s`` (one
        ``To Pitch (ac)`` 75–600 Hz + one ``To Intensity`` per take),
        ``praat_own_s`` (the two pitch passes extraction makes per take, with
        its own ranges), all in seconds, best of ``repeat``.
    features : FeatureSet
        The result of the last extraction run.
    """
    import parselmouth
    from parselmouth.praat import call

    from bayes_sfc.corpus.audio import load_audio
    from bayes_sfc.features.acoustic import AcousticSettings, measure_pitch
    from bayes_sfc.features.extract import extract_features, pitch_ranges

    st = AcousticSettings()
    sounds = []
    for u in corpus:
        y, sr = load_audio(u.audio)
        sounds.append(parselmouth.Sound(y, sampling_frequency=sr))
    ranges = pitch_ranges(corpus, settings=st)
    actors = [u.actor for u in corpus]

    def praat_only():
        for s in sounds:
            call(s, "To Pitch (ac)", 0.01, 75, 15, "no", 0.03, 0.45, 0.01, 0.35, 0.14, 600)
            call(s, "To Intensity", 75, 0.0, "yes")

    def praat_own():
        for s, a in zip(sounds, actors):
            measure_pitch(s, floor=st.first_pass_floor, ceiling=st.first_pass_ceiling, time_step=st.time_step)
            measure_pitch(s, floor=ranges[a][0], ceiling=ranges[a][1], time_step=st.time_step)

    out = {}

    def extraction():
        out["fs"] = extract_features(corpus, settings=st, hash_files=False)

    t = interleaved_best({"extract_s": extraction, "praat_s": praat_only, "praat_own_s": praat_own}, repeat)
    return {"n_takes": len(corpus), "audio_s": sum(s.duration for s in sounds), **t}, out["fs"]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("emodb", nargs="?", default=str(EMODB))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if not Path(args.emodb).is_dir():
        print(f"skipped: {args.emodb} not found", file=sys.stderr)
        return 0

    from bayes_sfc.corpus.emodb import read_emodb

    t = time.perf_counter()
    corpus = read_emodb(args.emodb)
    t_read = time.perf_counter() - t
    r, _ = extraction_timings(corpus, repeat=args.repeat)
    print(f"EmoDB: {r['n_takes']} takes, {r['audio_s']:.1f} s of audio; corpus reading {t_read:.2f} s")
    print(f"extraction / audio duration          : {r['extract_s'] / r['audio_s']:8.4f}  (real-time factor)")
    print(f"extraction / bare Praat calls        : {r['extract_s'] / r['praat_s']:8.2f}")
    print(f"extraction / its own 2 pitch passes  : {r['extract_s'] / r['praat_own_s']:8.2f}")
    print(f"reading labels / bare Praat          : {t_read / r['praat_s']:8.2f}")
    print(f"(context: extraction {r['extract_s']:.2f} s, Praat calls {r['praat_s']:.2f} s, "
          f"its own pitch passes {r['praat_own_s']:.2f} s, best of {args.repeat})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
