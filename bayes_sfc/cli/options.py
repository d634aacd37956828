"""Options shared by several commands (one place, as in MFA's CLI).

Every numeric option of every command is declared with :func:`add_number`,
which takes its type and range from :data:`LIMITS`: a value outside the range
(or NaN/inf for a float) is refused by the parser with one last line
``bayes-sfc CMD: error: argument --OPT: ...`` and exit status 2, before any
work is done.

Renamed options keep their old name for one release (:func:`add_deprecated_alias`):
the old name sets the same value, through the same checks, and the command logs
one warning naming the new one.
"""

from __future__ import annotations

import argparse
import math

from ..seeds import SEED_MAX

#: (command, option) -> (type, smallest, largest); floats are also refused when not finite.
LIMITS: dict[tuple[str, str], tuple[type, float, float]] = {
    ("*", "--seed"): (int, 0, SEED_MAX),
    ("convert", "--samples"): (int, 1, 10_000),
    ("demo", "--samples"): (int, 1, 1_000),
    ("evaluate", "--samples"): (int, 2, 1_000),
    ("evaluate", "--draws"): (int, 2, 100_000),
    ("evaluate", "--max-inputs"): (int, 1, 1_000_000),
    ("fit", "--steps"): (int, 1, 10_000_000),
    ("fit", "--take-steps"): (int, 1, 10_000_000),
    ("fit", "--draws"): (int, 1, 100_000),
    ("fit", "--warmup"): (int, 0, 1_000_000),
    ("fit", "--nuts-samples"): (int, 1, 1_000_000),
    ("fit", "--samples"): (int, 1, 1_000_000),          # deprecated alias of --nuts-samples
    ("fit", "--hidden"): (int, 1, 1_024),
    ("fit", "--take-hidden"): (int, 1, 256),
    ("render", "--fps"): (float, 0.1, 240.0),
    ("render", "--width"): (int, 64, 4096),
    ("render", "--head-gain"): (float, 0.0, 100.0),
}


def limits(command: str, flag: str) -> tuple[type, float, float]:
    """The (type, smallest, largest) of ``flag`` in ``command`` (see :data:`LIMITS`)."""
    return LIMITS.get((command, flag)) or LIMITS[("*", flag)]


def number(kind: type, lo: float, hi: float):
    """An argparse ``type`` accepting a ``kind`` (int or float) in ``lo`` … ``hi`` (finite)."""
    what = "an integer" if kind is int else "a number"
    rng = f"{lo} to {hi}" if kind is int else f"{lo:g} to {hi:g}"

    def parse(s: str):
        try:
            v = kind(s.strip())
        except (ValueError, AttributeError):
            raise argparse.ArgumentTypeError(f"must be {what} from {rng}, got {s!r}") from None
        if (kind is float and not math.isfinite(v)) or not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be {what} from {rng}, got {s!r}")
        return v

    parse.__name__ = kind.__name__     # argparse names the type in some messages
    return parse


def add_number(p: argparse.ArgumentParser, command: str, flag: str, **kw) -> None:
    """Add the numeric option ``flag`` of ``command`` with its type and range from :data:`LIMITS`."""
    kind, lo, hi = limits(command, flag)
    kw.setdefault("metavar", "N")
    p.add_argument(flag, type=number(kind, lo, hi), **kw)


#: where the parser records the deprecated names given (read by :func:`deprecation_messages`)
DEPRECATED_DEST = "_deprecated_options"


class _DeprecatedAlias(argparse.Action):
    """Stores the value under the new option's ``dest`` and records that the old name was used."""

    def __init__(self, option_strings, dest, *, new: str, **kw):
        super().__init__(option_strings, dest, **kw)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, True if self.nargs == 0 else values)
        used = getattr(namespace, DEPRECATED_DEST, None) or {}
        used[option_string] = self.new
        setattr(namespace, DEPRECATED_DEST, used)


def add_deprecated_alias(p: argparse.ArgumentParser, command: str, old: str, new: str, **kw) -> None:
    """Accept ``old`` as a hidden, deprecated name of the option ``new`` (added before) for one release.

    The value goes to ``new``'s destination; numeric options are checked by the range of
    ``(command, old)`` in :data:`LIMITS` (the same as ``new``'s).  The parsed namespace records
    the old names used; :func:`deprecation_messages` words the warnings (the CLI logs each once).
    """
    dest = new.lstrip("-").replace("-", "_")
    if (command, old) in LIMITS:
        kind, lo, hi = limits(command, old)
        kw.setdefault("type", number(kind, lo, hi))
    p.add_argument(old, dest=dest, action=_DeprecatedAlias, new=new, default=argparse.SUPPRESS,
                   help=argparse.SUPPRESS, **kw)


def deprecation_messages(args: argparse.Namespace) -> list[str]:
    """One line per deprecated option name given on the command line (each once)."""
    used = getattr(args, DEPRECATED_DEST, None) or {}
    return [f"{old} is deprecated and will be removed in the next release; use {new}" for old, new in used.items()]


def add_seed(p: argparse.ArgumentParser) -> None:
    add_number(p, "*", "--seed", default=0, metavar="S",
               help=f"seed of every random operation, 0 to {SEED_MAX} (default 0)")


def add_force(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true", help="replace an existing output")


def add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def inventory_name(s: str) -> str:
    """argparse ``type`` of ``--inventory``: ``auto`` or a shipped inventory (checked lazily, no heavy import)."""
    if s == "auto":
        return s
    # lazy: --help imports every command module (cli/main.py); the library loads when the command runs
    from ..corpus.inventory import INVENTORIES

    if s not in INVENTORIES:
        raise argparse.ArgumentTypeError(f"unknown phone inventory {s!r}; known: auto, {', '.join(INVENTORIES)}")
    return s


def add_inventory(p: argparse.ArgumentParser) -> None:
    p.add_argument("--inventory", default="auto", type=inventory_name,
                   help="phone inventory of the corpus (auto, fr-ipa, fr-sampa, de-sampa, en-arpabet, en-ipa, ja-ipa)")
