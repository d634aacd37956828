"""Run Praat's eSpeak on a list of sentences in a fresh process (used by speech.py).

eSpeak (inside Praat) keeps internal state from one synthesis to the next, so the
same text comes out slightly different (durations within ~1 %) depending on
what was synthesised before in the process; seeding Praat's or the C library's
random generator does not change that.  A fresh process that synthesises the
sentences in a fixed order gives the same output every time, which is what the
byte-identical corpus needs.

Usage: ``python _espeak_worker.py OUT.npz`` with JSON ``{"voice": ..., "texts": [...]}``
on stdin.  For text k, OUT.npz holds ``samples_k`` (float64, eSpeak's rate),
``rate_k``, ``xmin_k`` and ``tiers_k`` (JSON: tier name -> list of [start, end, label]).
This file imports nothing from bayes_sfc.
"""

import json
import sys

import numpy as np
from parselmouth.praat import call


def _tier(tg, index):
    n = int(call(tg, "Get number of intervals", index))
    return [[float(call(tg, "Get start time of interval", index, i)),
             float(call(tg, "Get end time of interval", index, i)),
             str(call(tg, "Get label of interval", index, i))] for i in range(1, n + 1)]


def main():
    job = json.loads(sys.stdin.read())
    synth = call("Create SpeechSynthesizer", job.get("language", "French (France)"), job["voice"])
    out = {}
    for k, text in enumerate(job["texts"]):
        tg, snd = call(synth, "To Sound", text, "yes")
        n = int(call(tg, "Get number of tiers"))
        tiers = {call(tg, "Get tier name", i): _tier(tg, i) for i in range(1, n + 1)}
        out[f"samples_{k}"] = np.asarray(snd.values, dtype=float).mean(axis=0)
        out[f"rate_{k}"] = np.float64(snd.sampling_frequency)
        out[f"xmin_{k}"] = np.float64(snd.xmin)
        out[f"tiers_{k}"] = np.array(json.dumps(tiers, ensure_ascii=False))
    np.savez(sys.argv[1], **out)


if __name__ == "__main__":
    main()
