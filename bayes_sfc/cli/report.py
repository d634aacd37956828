"""``bayes-sfc report features|generators|conversion|visual|evaluation|audition --out DIR``: regenerate a report in ``reports/``."""

from __future__ import annotations

import argparse

from .options import add_quiet, add_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("which", choices=("features", "generators", "conversion", "visual", "evaluation", "audition"), help="which report")
    p.add_argument("--out", default="reports", metavar="DIR", help="output folder (default reports)")
    p.add_argument("--shared-data", default=None, metavar="DIR",
                   help="real data folder (default ../shared/data beside the current folder, if present)")
    p.add_argument("--fast", action="store_true", help="fewer steps and draws (for tests)")
    add_seed(p)
    add_quiet(p)


def run(args) -> int:
    from pathlib import Path

    from ..io import atomic_write_json, atomic_write_text

    shared = Path(args.shared_data) if args.shared_data else Path.cwd().parent / "shared" / "data"
    shared = shared if shared.is_dir() else None
    out = Path(args.out)
    if args.which == "evaluation":     # evaluation.md + metrics.json + eval_*.png
        from ..evaluation.evaluation_report import build_report

        metrics, md, _ = build_report(shared_data=shared, out=out, seed=args.seed, fast=args.fast,
                                      progress=not args.quiet)
        atomic_write_json(out / "metrics.json", metrics)
        atomic_write_text(out / "evaluation.md", md)
        print(md)
        print(f"wrote {out / 'evaluation.md'} and {out / 'metrics.json'}")
        return 0
    if args.which == "features":
        from ..evaluation.features_report import build_report

        metrics, md = build_report(shared_data=shared, synthetic_seed=args.seed, progress=not args.quiet)
    elif args.which == "audition":     # audition.md + audition_screenshot.png (headless Chromium)
        from ..audition.report import build_report

        metrics, md = build_report(out=out, seed=args.seed, fast=args.fast, progress=not args.quiet)
    elif args.which in ("conversion", "visual"):
        if args.which == "conversion":
            from ..evaluation.conversion_report import build_report
        else:
            from ..evaluation.visual_report import build_report

        metrics, md = build_report(shared_data=shared, out=out, seed=args.seed, fast=args.fast,
                                   progress=not args.quiet)
    else:
        from ..evaluation.generators_report import build_report

        metrics, md = build_report(shared_data=shared, out=out, seed=args.seed, fast=args.fast,
                                   progress=not args.quiet)
    atomic_write_json(out / f"{args.which}.json", metrics)
    atomic_write_text(out / f"{args.which}.md", md)
    print(md)
    print(f"wrote {out / (args.which + '.md')} and {out / (args.which + '.json')}")
    return 0
