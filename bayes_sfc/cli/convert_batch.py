"""``bayes-sfc convert-batch SCRIPT.csv --model MODEL --out DIR [--scheduler ADDRESS] [--workers N]``.

Converts every line of a script (CSV: wav, textgrid, motion, attitude, samples,
seed, actor; see :mod:`bayes_sfc.synthesis.batch`) on Dask, each into
``DIR/<line name>/``.  Complete lines are skipped (resumable), a bad line is
reported and does not stop the others; the per-line table is printed and
written to ``DIR/batch_report.json``.  Exit status 2 when a line failed.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import InputError
from .options import add_force, add_quiet


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("script", metavar="SCRIPT.csv",
                   help="lines to convert: wav, textgrid, motion, attitude, samples, seed, actor (paths relative to the CSV)")
    p.add_argument("--model", required=True, metavar="MODEL", help="model folder written by `bayes-sfc fit`")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (one sub-folder per line)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running dask.distributed scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default 2, at most the CPU count)")
    add_force(p)
    add_quiet(p)


def _table(rows) -> str:
    w = max([len("line")] + [len(r["name"]) for r in rows])
    out = [f"{'row':>4}  {'line':<{w}}  {'status':<7}  detail"]
    for r in rows:
        if r["status"] == "failed":
            detail = r["error"]
        elif r["status"] == "done":
            rms = r.get("f0_rms_diff_st")
            detail = f"{r.get('variants', '?')} variants" + (f", f0 off target {rms:.2f} st RMS" if rms is not None else "") \
                + f" in {r['elapsed_s']:.1f} s"
        else:
            detail = "already complete"
        out.append(f"{r['row']:>4}  {r['name']:<{w}}  {r['status']:<7}  {detail}")
    return "\n".join(out)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..synthesis.batch import convert_batch

    if args.workers is not None and args.workers < 1:
        raise InputError(None, f"--workers must be at least 1, got {args.workers}")
    res = convert_batch(args.script, model=args.model, out=args.out, scheduler=args.scheduler, workers=args.workers,
                        force=args.force, progress=not args.quiet)
    print(_table(res.lines))
    c = res.report["counts"]
    lpm = res.report["lines_per_minute"]
    print(f"{c['done']} converted, {c['skipped']} already complete, {c['failed']} failed in "
          f"{res.report['elapsed_s']:.1f} s" + (f" ({lpm:.1f} lines/minute)" if lpm else ""))
    if res.failed:
        print(f"bayes-sfc: error: {len(res.failed)} of {len(res.lines)} lines failed; "
              f"the per-line table is in {res.report_path}", file=sys.stderr)
        return 2
    print(f"wrote {res.report_path}")
    return 0
