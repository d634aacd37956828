"""``bayes-sfc export MOTION.csv --out FILE.csv|FILE.glb|FILE.gltf`` or ``--variants DIR --out FOLDER``.

Writes a variant's motion for animation tools: ``.csv`` is an ARKit blendshape
CSV in the column layout of Live Link Face recordings
(:mod:`bayes_sfc.export.arkit`), ``.glb``/``.gltf`` a glTF 2.0 file with
morph-target animation on a small procedural head whose 52 targets carry the
ARKit names (:mod:`bayes_sfc.export.gltf`).  ``--variants DIR`` exports every
``variant_*.csv`` of a ``bayes-sfc convert`` folder into ``FOLDER`` in the
formats of ``--format`` (default ``arkit,gltf``: ``variant_01_arkit.csv``,
``variant_01.glb``).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from ..errors import InputError, OutputError
from .options import add_force

#: no JAX here: :func:`bayes_sfc.cli.main.main` skips configuring it
USES_JAX = False

FORMATS = {"arkit": "_arkit.csv", "gltf": ".glb", "gltf-json": ".gltf"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("motion", nargs="?", metavar="MOTION_CSV", help="a motion file (CSV: time + ARKit channels)")
    p.add_argument("--variants", default=None, metavar="DIR", help="export every variant_*.csv of this conversion folder")
    p.add_argument("--out", required=True, metavar="FILE|FOLDER",
                   help="output file (.csv Live Link Face, .glb or .gltf); with --variants a folder")
    p.add_argument("--format", default="arkit,gltf", metavar="F,F",
                   help="with --variants: comma-separated formats among arkit, gltf (.glb), gltf-json (.gltf)")
    p.add_argument("--head-units", choices=("radians", "degrees"), default="radians",
                   help="units of the head and eye rotations in the CSV (default radians)")
    add_force(p)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..export import EXPORT_SUFFIXES, export_motion

    log = logging.getLogger("bayes_sfc.cli.export")
    out = Path(args.out)
    if args.variants is None:
        if args.motion is None:
            raise InputError(None, "no motion file given (MOTION_CSV or --variants DIR)")
        if out.suffix.lower() not in EXPORT_SUFFIXES:
            raise OutputError(out, f"unsupported export format {out.suffix or '(no suffix)'!r}; use .csv, .glb or .gltf")
        if out.exists() and not args.force:
            raise OutputError(out, "output file exists; pass --force to overwrite it")
        jobs = [(Path(args.motion), out)]
    else:
        if args.motion is not None:
            raise InputError(None, "give either a motion file or --variants DIR, not both")
        vdir = Path(args.variants)
        if not vdir.is_dir():
            raise InputError(vdir, "variants folder not found")
        paths = sorted(vdir.glob("variant_*.csv"))
        if not paths:
            raise InputError(vdir, "no variant_*.csv motion files in this folder (was convert run with --motion?)")
        fmts = [f.strip() for f in args.format.split(",") if f.strip()]
        bad = [f for f in fmts if f not in FORMATS]
        if bad or not fmts:
            raise InputError(None, f"unknown --format {', '.join(bad) or '(empty)'}; choose among {', '.join(FORMATS)}")
        if out.exists() and not out.is_dir():
            raise OutputError(out, "output exists and is not a folder")
        jobs = [(p, out / f"{p.stem}{FORMATS[f]}") for p in paths for f in fmts]
        clash = [str(o) for _, o in jobs if o.exists()]
        if clash and not args.force:
            raise OutputError(clash[0], "output file exists; pass --force to overwrite it")
    for src, dst in jobs:
        r = export_motion(src, dst, head_units=args.head_units)
        n = len(r.times) if hasattr(r, "times") else r.n_frames
        missing = len(r.missing)
        print(f"wrote {dst} ({n} frames" + (f"; {missing} of the 52 ARKit blendshapes absent, written as 0" if missing
                                            else "") + ")")
    log.debug("exported %d files", len(jobs))
    return 0
