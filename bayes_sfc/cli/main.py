"""``bayes-sfc`` command line: one module per command, imported only when run.

Every :class:`~bayes_sfc.errors.BayesSfcError` ends the program with one line
``bayes-sfc: error: <file>: <problem>`` and exit status 2.

Logging: library code logs through :mod:`logging` (one logger per module, under
``bayes_sfc``); the global ``--quiet`` (warnings and errors only, no progress
bars) and ``--verbose`` (debug messages, with the logger names) flags, given
before the command, set the level of the ``bayes_sfc`` logger, whose messages go
to stderr.  A command's own ``--quiet`` also lowers the level to warnings.
Progress bars stay on the terminal (stderr).

JAX: before running a command, :func:`main` calls
:func:`bayes_sfc.jaxconfig.configure_jax` (before anything imports JAX), unless
the command's module says ``USES_JAX = False`` (``render``, ``export``: they need
no JAX, and importing it would cost them most of their start-up).  ``--help``
never imports JAX.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import importlib
import logging
import os
import signal
import sys
import warnings

from .. import __version__
from ..errors import BayesSfcError

#: command name -> (module, one-line help)
COMMANDS = {
    "extract": ("bayes_sfc.cli.extract", "measure per-syllable prosodic features of a corpus"),
    "fit": ("bayes_sfc.cli.fit", "fit the Bayesian contour generators, GV posterior and baseline"),
    "convert": ("bayes_sfc.cli.convert", "turn a neutral take into N expressive variants"),
    "convert-batch": ("bayes_sfc.cli.convert_batch", "convert every line of a CSV script on Dask (resumable)"),
    "evaluate": ("bayes_sfc.cli.evaluate", "score a fitted model on the held-out sentences of a corpus"),
    "demo": ("bayes_sfc.cli.demo", "run the whole pipeline on the embedded corpus"),
    "report": ("bayes_sfc.cli.report", "regenerate a report (features, generators, conversion, visual, evaluation, audition, voice-quality, voice-model) in reports/"),
    "render": ("bayes_sfc.cli.render", "draw motion files as cartoon faces side by side (MP4 with audio, or GIF)"),
    "audition": ("bayes_sfc.cli.audition", "write a static HTML page to listen to conversions (with a blind A/B/X test)"),
    "export": ("bayes_sfc.cli.export", "write a variant's motion as a Live Link Face ARKit CSV or an animated glTF head"),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bayes-sfc", description="Bayesian superposition of functional contours: "
                                "learn attitude-specific audio-visual prosody and convert neutral speech.")
    p.add_argument("--version", action="version", version=f"bayes-sfc {__version__}")
    lv = p.add_mutually_exclusive_group()
    lv.add_argument("-q", "--quiet", dest="log_quiet", action="store_true",
                    help="log warnings and errors only, no progress bars (give before the command)")
    lv.add_argument("-v", "--verbose", dest="log_verbose", action="store_true",
                    help="log debug messages too (give before the command)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, (mod, help_) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_, description=help_)
        importlib.import_module(mod).add_arguments(sp)
        sp.set_defaults(_module=mod)
    return p


class Terminated(KeyboardInterrupt):
    """A termination signal (SIGTERM, SIGHUP) turned into an interrupt, so that every
    ``finally`` (and :func:`bayes_sfc.io.atomic_dir`'s clean-up) runs as for Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def _signals_as_interrupts():
    """Turn SIGTERM and SIGHUP into :class:`Terminated` while a command runs (main thread only).

    A second signal during the clean-up is ignored; a child process forked meanwhile
    keeps the default behaviour (it dies at once).
    """
    pid = os.getpid()
    sigs = [getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n)]

    def handler(signum, frame):
        if os.getpid() != pid:                 # a forked child: behave as without us
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        for s in sigs:                         # let the clean-up finish
            signal.signal(s, signal.SIG_IGN)
        raise Terminated(signum)

    old = {}
    try:
        for s in sigs:
            old[s] = signal.signal(s, handler)
    except ValueError:                         # not the main thread: leave signals alone
        pass
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _collect_quietly() -> None:
    """Collect what the failed command left (figures, animations) without letting their
    warnings print after the error line."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gc.collect()


class _StderrHandler(logging.StreamHandler):
    """Writes to the *current* ``sys.stderr`` (pytest's capsys and redirections replace it)."""

    def __init__(self):
        super().__init__()

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value):
        pass


def configure_logging(level: int = logging.INFO) -> logging.Logger:
    """Send the ``bayes_sfc`` loggers' messages of ``level`` and above to stderr (idempotent).

    Examples
    --------
    >>> import logging
    >>> configure_logging(logging.WARNING).level == logging.WARNING
    True
    """
    logger = logging.getLogger("bayes_sfc")
    handler = next((h for h in logger.handlers if isinstance(h, _StderrHandler)), None)
    if handler is None:
        handler = _StderrHandler()
        logger.addHandler(handler)
        logger.propagate = False
    fmt = "bayes-sfc: %(name)s: %(levelname)s: %(message)s" if level <= logging.DEBUG else "bayes-sfc: %(message)s"
    handler.setFormatter(logging.Formatter(fmt))
    logger.setLevel(level)
    handler.setLevel(level)
    return logger


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0

    quiet = args.log_quiet or bool(getattr(args, "quiet", False))
    if args.log_quiet and hasattr(args, "quiet"):
        args.quiet = True                    # the global flag hides the command's progress bars too
    configure_logging(logging.DEBUG if args.log_verbose else logging.WARNING if quiet else logging.INFO)
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from .options import deprecation_messages

    for msg in deprecation_messages(args):
        logging.getLogger("bayes_sfc.cli").warning(msg)
    command = importlib.import_module(args._module)
    if getattr(command, "USES_JAX", True):
        # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
        from ..jaxconfig import configure_jax

        configure_jax()
    message, code = None, 0
    with _signals_as_interrupts():
        try:
            return int(command.run(args) or 0)
        except BayesSfcError as e:
            message, code = f"bayes-sfc: error: {e}", 2
        except Terminated as e:
            message, code = f"bayes-sfc: terminated by {signal.Signals(e.signum).name}", 128 + e.signum
        except KeyboardInterrupt:
            message, code = "bayes-sfc: interrupted", 130
    _collect_quietly()      # the exception and its frames are gone now
    print(message, file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
