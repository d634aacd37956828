"""Options shared by several commands (one place, as in MFA's CLI).

Every numeric option of every command is declared with :func:`add_number`,
which takes its type and range from :data:`LIMITS`: a value outside the range
(or NaN/inf for a float) is refused by the parser with one last line
``bayes-sfc CMD: error: argument --OPT: ...`` and exit status 2, before any
work is done.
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
    ("fit", "--draws"): (int, 1, 100_000),
    ("fit", "--warmup"): (int, 0, 1_000_000),
    ("fit", "--samples"): (int, 1, 1_000_000),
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
    from ..corpus.inventory import INVENTORIES

    if s not in INVENTORIES:
        raise argparse.ArgumentTypeError(f"unknown phone inventory {s!r}; known: auto, {', '.join(INVENTORIES)}")
    return s


def add_inventory(p: argparse.ArgumentParser) -> None:
    p.add_argument("--inventory", default="auto", type=inventory_name,
                   help="phone inventory of the corpus (auto, fr-ipa, fr-sampa, de-sampa, en-arpabet, en-ipa, ja-ipa)")
