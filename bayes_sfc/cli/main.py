"""``bayes-sfc`` command line: one module per command, imported only when run.

Every :class:`~bayes_sfc.errors.BayesSfcError` ends the program with one line
``bayes-sfc: error: <file>: <problem>`` and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__

#: command name -> (module, one-line help)
COMMANDS = {
    "extract": ("bayes_sfc.cli.extract", "measure per-syllable prosodic features of a corpus"),
    "fit": ("bayes_sfc.cli.fit", "fit the Bayesian contour generators, GV posterior and baseline"),
    "convert": ("bayes_sfc.cli.convert", "turn a neutral take into N expressive variants"),
    "evaluate": ("bayes_sfc.cli.evaluate", "score a fitted model on the held-out sentences of a corpus"),
    "demo": ("bayes_sfc.cli.demo", "run the whole pipeline on the embedded corpus"),
    "report": ("bayes_sfc.cli.report", "regenerate a report (features, generators, conversion, visual, evaluation) in reports/"),
    "render": ("bayes_sfc.cli.render", "draw motion files as cartoon faces side by side (MP4 with audio, or GIF)"),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bayes-sfc", description="Bayesian superposition of functional contours: "
                                "learn attitude-specific audio-visual prosody and convert neutral speech.")
    p.add_argument("--version", action="version", version=f"bayes-sfc {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, (mod, help_) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_, description=help_)
        importlib.import_module(mod).add_arguments(sp)
        sp.set_defaults(_module=mod)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    from ..errors import BayesSfcError

    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except BayesSfcError as e:
        print(f"bayes-sfc: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bayes-sfc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
