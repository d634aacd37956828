"""``bayes-sfc convert --model M --wav W --textgrid T (--attitude A | --blend A:W,B:W) [--intensity X] --samples N --out DIR``."""

from __future__ import annotations

import argparse

from .options import add_force, add_inventory, add_number, add_quiet, add_seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, metavar="MODEL", help="model folder written by `bayes-sfc fit`")
    p.add_argument("--wav", required=True, metavar="W", help="neutral take (wav, any rate; multi-channel is mixed to mono)")
    p.add_argument("--textgrid", required=True, metavar="T", help="its phone alignment (TextGrid)")
    p.add_argument("--motion", default=None, metavar="CSV", help="its motion (CSV: time + channels), warped per variant")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--attitude", "--style", dest="style", metavar="A", help="target attitude (style)")
    g.add_argument("--blend", default=None, metavar="A:W,B:W",
                   help="a blend of attitudes at the style level of the posterior, e.g. doubtful:0.6,ironic:0.4 "
                        "(weights >= 0, normalised to sum to 1; take model only)")
    p.add_argument("--intensity", default="1", metavar="X",
                   help="scale of the style's departure from neutral: 0 = neutral, 1 = the style (default), "
                        "up to 1.5 (take model only)")
    add_number(p, "convert", "--samples", default=5, help="number of variants (default 5)")
    p.add_argument("--actor", default=None, help="use this training actor's generators (default: a new speaker)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--no-gv", action="store_true", help="skip GV equalisation")
    p.add_argument("--no-process", action="store_true",
                   help="variants without process draws (only the posterior uncertainty of the mean contour)")
    p.add_argument("--independent-variants", action="store_true",
                   help="take model: each variant draws its own sentence effect (and new-speaker deviations), as if "
                        "of a different line; default: the variants are repeated takes of this one line")
    p.add_argument("--method", choices=("bayes", "baseline"), default="bayes",
                   help="posterior variants (default) or the deterministic baseline's single contour (needs --actor)")
    p.add_argument("--vocoder", choices=("auto", "psola", "world"), default="auto",
                   help="resynthesis: Praat overlap-add, or the WORLD vocoder (which also renders the variants' "
                        "voice quality); auto (default): world for a model with a voice-quality take model, "
                        "psola otherwise")
    add_inventory(p)
    add_seed(p)
    add_force(p)
    add_quiet(p)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..io import check_output
    from ..synthesis.control import check_intensity, parse_blend

    # cheap checks first: a bad value fails before the model is loaded
    intensity = check_intensity(args.intensity)
    blend = parse_blend(args.blend) if args.blend is not None else None
    check_output(args.out, force=args.force, what="output folder")    # before loading anything
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..models.store import load_model
    from ..synthesis.convert import convert

    model = load_model(args.model)
    res = convert(model, wav=args.wav, textgrid=args.textgrid, motion=args.motion, style=args.style,
                  samples=args.samples, actor=args.actor, out=args.out, seed=args.seed, force=args.force,
                  inventory=args.inventory, gv=not args.no_gv, model_path=args.model, progress=not args.quiet,
                  method=args.method, process=not args.no_process, vocoder=args.vocoder, intensity=intensity,
                  blend=blend, one_line=not args.independent_variants)
    m = res.manifest
    control = "" if m.get("intensity", 1.0) == 1.0 else f" at intensity {m['intensity']:g}"
    print(f"{len(m['variants'])} variants of {m['input']['n_syllables']} syllables in style {m['style']!r}{control} "
          f"({m['actor']}), input register {m['input']['register_hz']:.1f} Hz:")
    for v in m["variants"]:
        print(f"  {v['name']}: {v['durations']['total_s']:.2f} s, f0 off target by "
              f"{v['measured']['f0_rms_diff_st']:.2f} st RMS" + (f", {v['clipped_samples']} samples clipped"
                                                                 if v["clipped_samples"] else ""))
    print(f"wrote {res.out}/ ({len(res.files)} files) in {m['elapsed_s']:.1f} s")
    return 0
