"""``bayes-sfc report NAME --out DIR``: regenerate a report in ``reports/``.

``NAME`` is a key of :data:`bayes_sfc.reports.REPORTS` (features, generators, sbc,
conversion, visual, evaluation, audition, voice-quality, voice-model); the report's module
builds it (:mod:`bayes_sfc.reports`), this command writes its metrics and
markdown files, both or neither.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ..reports import REPORTS, ReportContext, builder, files, sections
from .options import add_quiet, add_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("which", choices=tuple(REPORTS), help="which report")
    p.add_argument("--out", default="reports", metavar="DIR", help="output folder (default reports)")
    p.add_argument("--shared-data", default=None, metavar="DIR",
                   help="real data folder (default ../shared/data beside the current folder, if present)")
    p.add_argument("--fast", action="store_true", help="fewer steps and draws (for tests)")
    p.add_argument("--only", default=None, metavar="A,B",
                   help="build only these sections (generators: lso, new_speaker, nuts, embedded; voice-model: heldout, "
                        "conversions, embedded, copies, gap); the report "
                        "says which it holds")
    add_seed(p)
    add_quiet(p)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..io import atomic_files, check_output, json_text, probe_writable

    if args.shared_data is not None:
        shared = Path(args.shared_data)
        if not shared.is_dir():
            raise InputError(shared, "--shared-data: folder not found (leave the option out to skip the real data)")
    else:
        shared = Path.cwd().parent / "shared" / "data"
        shared = shared if shared.is_dir() else None
    only = None
    if args.only is not None:
        have = sections(args.which)
        only = tuple(s.strip() for s in args.only.split(",") if s.strip())
        bad = [s for s in only if s not in have]
        if not have or bad or not only:
            raise InputError(None, f"--only: report {args.which!r} has "
                             + (f"the sections {', '.join(have)}" if have else "no sections")
                             + (f", not {', '.join(bad)}" if bad else ""))
    # the output is checked before the work (a report takes seconds to minutes)
    out = probe_writable(check_output(args.out, force=True, what="report folder"))
    if out.exists() and not out.is_dir():
        raise InputError(out, "is not a folder; --out names the report folder")
    ctx = ReportContext(out=out, seed=args.seed, fast=args.fast, progress=not args.quiet, shared_data=shared,
                        only=only)
    report = builder(args.which)(ctx)
    names = files(args.which)          # (metrics, markdown), e.g. metrics.json + evaluation.md
    with atomic_files(out, names) as stage:     # both files or neither
        (stage / names[0]).write_text(json_text(report.metrics), encoding="utf-8")
        (stage / names[1]).write_text(report.markdown, encoding="utf-8")
    print(report.markdown)
    print(f"wrote {out / names[1]} and {out / names[0]}")
    return 0
