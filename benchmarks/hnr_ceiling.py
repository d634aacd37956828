"""How far can WORLD raise a nucleus's HNR?  Measured against WORLD's own copy, in one run.

On the first ``--takes`` neutral EmoDB takes (``../shared/data/emodb``), Praat's HNR
per syllable nucleus (the project's voice-quality features) of

- WORLD's unchanged copy (the baseline of the HNR control,
  :func:`bayes_sfc.synthesis.voice.world_copy_hnr`),
- the copy with D4C's aperiodicity lowered by 10 and 30 dB,
- the copy with a wholly periodic excitation in every voiced frame,
- that, with the f0 contour also smoothed (9 frames, log Hz),
- the copy with f0 raised by 2 and by 4 semitones (what a new f0 alone does),

each printed as the mean change from the input take's HNR (dB) and the difference
from the copy's.  The HNR control of the WORLD backend can lower an HNR (a share
of the periodic power made aperiodic) but hardly raise it: this script measures
that ceiling.

Usage::

    python benchmarks/hnr_ceiling.py [--takes 12] [--emodb ../shared/data/emodb]
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.ndimage import uniform_filter1d

from bayes_sfc.corpus.export import write_utterance_textgrid
from bayes_sfc.sources import open_corpus
from bayes_sfc.synthesis.convert import load_neutral
from bayes_sfc.synthesis.voice import neutral_voice
from bayes_sfc.synthesis.world import identity_warp, world_analyse, world_resynthesise

VARIANTS = ("copy", "aperiodicity −10 dB", "aperiodicity −30 dB", "periodic", "periodic, smoothed f0",
            "f0 +2 st", "f0 +4 st")


def _variant(a, name: str):
    """The analysis and pitch points (original times, Hz; empty: WORLD's own f0) of one condition."""
    b = copy.copy(a)
    if name.startswith("aperiodicity"):
        b.ap = a.ap * 10 ** (-float(name.split("−")[1].split()[0]) / 10)
    elif name.startswith("periodic"):
        b.ap = np.where(a.f0[:, None] > 0, 1e-8, a.ap)
    v = a.f0 > 0
    if name == "periodic, smoothed f0":
        return b, a.times[v], np.exp(uniform_filter1d(np.log(a.f0[v]), 9))
    if name.startswith("f0 +"):
        return b, a.times[v], a.f0[v] * 2.0 ** (float(name.split("+")[1].split()[0]) / 12.0)
    return b, [], []


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--takes", type=int, default=12)
    ap.add_argument("--emodb", default=str(Path(__file__).resolve().parents[2] / "shared" / "data" / "emodb"))
    args = ap.parse_args(argv)
    if not Path(args.emodb).is_dir():
        print(f"EmoDB not found at {args.emodb}: nothing measured")
        return 0
    corpus = open_corpus(f"emodb:{args.emodb}")
    takes = [u for u in corpus if u.style == "neutral"][:args.takes]
    change = {k: [] for k in VARIANTS}
    with tempfile.TemporaryDirectory() as tmp:
        for u in takes:
            inp = load_neutral(u.audio, write_utterance_textgrid(u, Path(tmp) / f"{u.id}.TextGrid"),
                               inventory=u.inventory)
            lo, hi = inp.pitch_range
            a = world_analyse(inp.samples, inp.sr, f0_floor=lo, f0_ceil=hi, path=u.audio)
            nuc = np.array([[s.nucleus_phone.start, s.nucleus_phone.end] for s in inp.utt.syllables])
            h0 = neutral_voice(inp.samples, inp.sr, nuc, inp.pitch_range)[:, 1]
            for name in VARIANTS:
                b, pt, hz = _variant(a, name)
                y = world_resynthesise(inp.samples, inp.sr, pitch_t=pt, pitch_hz=hz,
                                       warp=identity_warp(len(inp.samples) / inp.sr), analysis=b, f0_floor=lo,
                                       f0_ceil=hi)
                change[name].append(neutral_voice(y, inp.sr, nuc, inp.pitch_range)[:, 1] - h0)
    d = {k: np.concatenate(v) for k, v in change.items()}
    ok = np.all([np.isfinite(v) for v in d.values()], axis=0)
    print(f"{len(takes)} neutral EmoDB takes, {int(ok.sum())} nuclei measured in every condition")
    print(f"{'condition':24s} {'HNR − input (dB)':>17s} {'− copy (dB)':>12s}")
    for k, v in d.items():
        print(f"{k:24s} {np.mean(v[ok]):17.2f} {np.mean(v[ok] - d['copy'][ok]):12.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
