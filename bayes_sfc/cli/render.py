"""``bayes-sfc render MOTION_CSV [...] --out FILE.mp4|FILE.gif [--audio WAV]`` or ``--variants DIR``.

Draws each motion as a cartoon face (side by side) and writes an MP4 (H.264,
with the audio muxed in as AAC) or a GIF.  ``--variants DIR`` renders every
``variant_*.csv`` of a ``bayes-sfc convert`` output folder, with the first
variant's audio when it is there (MP4 only).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError, OutputError
from .options import add_force, add_number, add_quiet

#: no JAX here: :func:`bayes_sfc.cli.main.main` skips configuring it
USES_JAX = False


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("motions", nargs="*", metavar="MOTION_CSV", help="motion files (CSV: time + channels)")
    p.add_argument("--variants", default=None, metavar="DIR",
                   help="render every variant_*.csv of this conversion folder (with variant_00's audio)")
    p.add_argument("--out", required=True, metavar="FILE", help="output video: FILE.mp4 or FILE.gif")
    p.add_argument("--audio", default=None, metavar="WAV", help="sound track to mux into the MP4")
    p.add_argument("--no-audio", action="store_true", help="with --variants: leave the variants' audio out")
    add_number(p, "render", "--fps", default=None,
                   help="frame rate (default: the motion's for MP4, 25 for GIF)")
    p.add_argument("--titles", default=None, metavar="A,B,C", help="comma-separated label of each face "
                   "(default: the file names)")
    add_number(p, "render", "--width", default=320, metavar="PX", help="width of one face in pixels (default 320)")
    add_number(p, "render", "--head-gain", default=1.0, metavar="G",
                   help="multiply the head angles by G to make them easier to see (default 1: true angles)")
    add_force(p)
    add_quiet(p)


def run(args) -> int:
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..io import check_output, probe_writable
    from ..render.face2d import driven_features
    from ..render.video import SUFFIXES, load_motion, render_video

    out = check_output(args.out, force=True, what="output video")
    if out.suffix.lower() not in SUFFIXES:
        raise OutputError(out, f"unsupported video format {out.suffix or '(no suffix)'!r}; use .mp4 or .gif")
    if out.is_dir():
        raise OutputError(out, "output is a folder; give a file name ending in .mp4 or .gif")
    if out.exists() and not args.force:
        raise OutputError(out, "output file exists; pass --force to overwrite it")
    probe_writable(out)                # a read-only folder fails now, before any drawing
    audio = args.audio
    if args.variants is not None:
        if args.motions:
            raise InputError(None, "give either motion files or --variants DIR, not both")
        vdir = Path(args.variants)
        if not vdir.is_dir():
            raise InputError(vdir, "variants folder not found")
        paths = sorted(vdir.glob("variant_*.csv"))
        if not paths:
            raise InputError(vdir, "no variant_*.csv motion files in this folder (was convert run with --motion?)")
        if audio is None and not args.no_audio and out.suffix.lower() == ".mp4":
            wav = paths[0].with_suffix(".wav")
            audio = str(wav) if wav.is_file() else None
    else:
        if not args.motions:
            raise InputError(None, "no motion file given (MOTION_CSV ... or --variants DIR)")
        paths = [Path(m) for m in args.motions]
    if args.titles is not None:
        titles = [t.strip() for t in args.titles.split(",")]
        if len(titles) != len(paths):
            raise InputError(None, f"--titles gives {len(titles)} labels for {len(paths)} motions")
    else:
        titles = [p.stem for p in paths]
    motions = []
    for p in paths:
        m, _ = load_motion(p)          # raises for a missing file or a motion with no known channel
        feats, ignored = driven_features(m.channels)
        print(f"{p}: {len(m.times)} frames, {m.times[-1]:.2f} s; drives {len(feats)} face features "
              f"from {len(m.channels) - len(ignored)} of its {len(m.channels)} channels")
        motions.append(m)
    res = render_video(motions, out, audio=audio, fps=args.fps, titles=titles, width=args.width,
                       head_gain=args.head_gain, progress=not args.quiet)
    w, h = res.size
    print(f"wrote {res.path} ({res.n_frames} frames at {res.fps:g} fps, {res.duration_s:.2f} s, {w}x{h}, "
          f"{'with audio ' + str(audio) if res.audio else 'no audio'}; {res.bytes / 1024:.0f} KiB) "
          f"in {res.elapsed_s:.1f} s ({res.frames_per_s:.0f} frames/s)")
    return 0
