"""WORLD vs PSOLA resynthesis speed, as a ratio measured in one run.

Prints the seconds of 5 WORLD resyntheses (:func:`bayes_sfc.synthesis.world.world_resynthesise`,
analysis included) and 5 Praat overlap-add resyntheses
(:func:`bayes_sfc.synthesis.psola.resynthesise`) of a 3 s line, each +2 st and
stretched ×1.2, and their ratio.  The line is EmoDB takes joined end to end
(``../shared/data/emodb``) or, without it, a toy harmonic signal.

Usage::

    python benchmarks/bench_vocoder.py [--repeat 5] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(argv=None) -> int:
    from bayes_sfc.reports.voice_quality import three_second_line, vocoder_speed

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    emodb = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "emodb"
    corpus = None
    if emodb.is_dir():
        from bayes_sfc.sources import open_corpus

        corpus = open_corpus(f"emodb:{emodb}")
    y, sr = three_second_line(corpus)
    r = vocoder_speed(y, sr, repeats=args.repeat)
    r["line"] = "EmoDB takes joined" if corpus is not None else "toy harmonic signal"
    print(f"{r['repeats']} resyntheses of a {r['line_s']:.1f} s line ({r['line']}): WORLD {r['world_s']:.2f} s, "
          f"PSOLA {r['psola_s']:.2f} s, WORLD/PSOLA = {r['world_over_psola']:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
