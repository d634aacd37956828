"""``bayes-sfc evaluate --model M --corpus C --out DIR [--json]``: held-out metrics of one model."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import InputError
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
    p.add_argument("--egemaps", action="store_true",
                   help="also score every set with the eGeMAPS listener (openSMILE functionals, all and prosody only)")
    p.add_argument("--vocoders", default="psola", metavar="V[,V]",
                   help="synthesis back-ends of the conversions: psola (default), world, or psola,world; world adds "
                        "converted_world, oracle_world (and oracle_world_vq with a voice-quality model)")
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
    vocoders = tuple(v.strip() for v in args.vocoders.split(",") if v.strip())
    if not vocoders or any(v not in ("psola", "world") for v in vocoders):
        raise InputError(None, f"--vocoders must be psola, world or psola,world; got {args.vocoders!r}")
    m = evaluate(args.model, args.corpus, out=args.out, samples=args.samples, seed=args.seed, num_draws=args.draws,
                 max_inputs=args.max_inputs, inventory=args.inventory, force=args.force, progress=not args.quiet,
                 egemaps=args.egemaps, vocoders=vocoders)
    if args.json:
        print(json.dumps(jsonable(m, str_keys=False), indent=1, sort_keys=True))
    else:
        print((Path(args.out) / "evaluation.md").read_text(encoding="utf-8"))
        print(f"wrote {args.out}/")
    return 0
