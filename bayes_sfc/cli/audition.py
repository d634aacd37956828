"""``bayes-sfc audition DIR [DIR ...] --out PAGE_DIR``: one static HTML page to listen to conversions.

Each ``DIR`` is an output folder of ``bayes-sfc convert``.  ``PAGE_DIR/index.html``
shows, per line, the neutral input and every variant (audio, and a face preview
where there is motion), the manifest's figures and the f0 plot;
``PAGE_DIR/abx.html`` is the blind A/B/X test whose answers the listener
downloads as JSON (score them with ``--score ANSWERS.json``).  Open the files
from disk: no server is needed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from .options import add_force, add_quiet, add_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dirs", nargs="*", metavar="DIR", help="output folders of `bayes-sfc convert`")
    p.add_argument("--out", required=True, metavar="PAGE_DIR",
                   help="folder of the page (index.html, abx.html and the media they use)")
    p.add_argument("--no-video", action="store_true", help="leave out the face previews (faster)")
    p.add_argument("--width", type=int, default=200, metavar="PX", help="width of a face preview (default 200)")
    p.add_argument("--score", default=None, metavar="ANSWERS.json",
                   help="instead of writing a page: score a listener's answers against PAGE_DIR/abx_key.json")
    add_seed(p)
    add_force(p)
    add_quiet(p)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..audition import build_audition, score_abx

    if args.score is not None:
        s = score_abx(args.score, Path(args.out) / "abx_key.json")
        print(f"{s['correct']} of {s['n']} A/B/X trials right"
              + (f" ({100 * s['proportion']:.0f} %, one-sided binomial p = {s['p_value']:.3g})" if s["n"] else ""))
        return 0
    if not args.dirs:
        raise InputError(None, "no conversion folder given (DIR ...)")
    if not 64 <= args.width <= 1024:
        raise InputError(None, f"--width must be between 64 and 1024 pixels, got {args.width}")
    r = build_audition(args.dirs, args.out, seed=args.seed, force=args.force, video=not args.no_video,
                       width=args.width, progress=not args.quiet)
    print(f"wrote {r.out}/index.html ({r.lines} lines, {r.variants} variants, {r.videos} face previews) and "
          f"{r.out}/abx.html ({r.trials} blind A/B/X trials; key in abx_key.json)")
    return 0
