"""``bayes-sfc report features|generators|sbc|conversion|visual|evaluation|audition|voice-quality --out DIR``: regenerate a report in ``reports/``."""

from __future__ import annotations

import argparse

from .options import add_quiet, add_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("which", choices=("features", "generators", "sbc", "conversion", "visual", "evaluation",
                                     "audition", "voice-quality"), help="which report")
    p.add_argument("--out", default="reports", metavar="DIR", help="output folder (default reports)")
    p.add_argument("--shared-data", default=None, metavar="DIR",
                   help="real data folder (default ../shared/data beside the current folder, if present)")
    p.add_argument("--fast", action="store_true", help="fewer steps and draws (for tests)")
    add_seed(p)
    add_quiet(p)


def run(args) -> int:
    from pathlib import Path

    from ..errors import InputError
    from ..io import atomic_files, check_output, json_text, probe_writable

    if args.shared_data is not None:
        shared = Path(args.shared_data)
        if not shared.is_dir():
            raise InputError(shared, "--shared-data: folder not found (leave the option out to skip the real data)")
    else:
        shared = Path.cwd().parent / "shared" / "data"
        shared = shared if shared.is_dir() else None
    # the output is checked before the work (a report takes seconds to minutes)
    out = probe_writable(check_output(args.out, force=True, what="report folder"))
    if out.exists() and not out.is_dir():
        raise InputError(out, "is not a folder; --out names the report folder")
    if args.which == "evaluation":     # evaluation.md + metrics.json + eval_*.png
        from ..evaluation.evaluation_report import build_report

        metrics, md, _ = build_report(shared_data=shared, out=out, seed=args.seed, fast=args.fast,
                                      progress=not args.quiet)
        names = ("metrics.json", "evaluation.md")
    elif args.which == "voice-quality":     # voice_quality.md + voice_quality.json
        from ..evaluation.voice_quality_report import build_report

        metrics, md = build_report(shared_data=shared, out=out, seed=args.seed, fast=args.fast,
                                   progress=not args.quiet)
        names = ("voice_quality.json", "voice_quality.md")
    else:
        if args.which == "features":
            from ..evaluation.features_report import build_report

            metrics, md = build_report(shared_data=shared, synthetic_seed=args.seed, progress=not args.quiet)
        elif args.which == "audition":     # audition.md + audition_screenshot.png (headless Chromium)
            from ..audition.report import build_report

            metrics, md = build_report(out=out, seed=args.seed, fast=args.fast, progress=not args.quiet)
        elif args.which == "sbc":     # sbc.md + sbc.json + sbc_ranks.png
            from ..evaluation.sbc_report import build_report

            metrics, md = build_report(shared_data=shared, out=out, seed=args.seed, fast=args.fast,
                                       progress=not args.quiet)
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
        names = (f"{args.which}.json", f"{args.which}.md")
    with atomic_files(out, names) as stage:     # both files or neither
        (stage / names[0]).write_text(json_text(metrics), encoding="utf-8")
        (stage / names[1]).write_text(md, encoding="utf-8")
    print(md)
    print(f"wrote {out / names[1]} and {out / names[0]}")
    return 0
