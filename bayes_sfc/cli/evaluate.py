"""``bayes-sfc evaluate --model M --corpus C --out DIR [--json]``: held-out metrics of one model."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .options import add_force, add_inventory, add_number, add_quiet, add_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, metavar="M", help="model folder written by `bayes-sfc fit`")
    p.add_argument("--corpus", required=True, metavar="C",
                   help="the corpus (emodb:DIR, mfa-svg:DIR, synthetic[:SEED] or a corpus folder); only the "
                        "sentences the model was not fitted on are scored")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (metrics.json, evaluation.md, figures)")
    add_number(p, "evaluate", "--samples", default=5, help="variants per converted line, at least 2 (diversity needs two; default 5)")
    add_number(p, "evaluate", "--draws", default=300, help="posterior draws for the contour metrics (default 300)")
    add_number(p, "evaluate", "--max-inputs", default=None, metavar="K",
                   help="convert at most K held-out neutral takes (default all)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON instead of the tables")
    add_inventory(p)
    add_seed(p)
    add_force(p)
    add_quiet(p)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..evaluation.evaluate import evaluate
    from ..io import check_output, jsonable

    check_output(args.out, force=args.force, what="output folder")    # before the corpus is read
    m = evaluate(args.model, args.corpus, out=args.out, samples=args.samples, seed=args.seed, num_draws=args.draws,
                 max_inputs=args.max_inputs, inventory=args.inventory, force=args.force, progress=not args.quiet)
    if args.json:
        print(json.dumps(jsonable(m, str_keys=False), indent=1, sort_keys=True))
    else:
        print((Path(args.out) / "evaluation.md").read_text(encoding="utf-8"))
        print(f"wrote {args.out}/")
    return 0
