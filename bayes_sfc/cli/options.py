"""Options shared by several commands (one place, as in MFA's CLI)."""

from __future__ import annotations

import argparse


def add_seed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="seed of every random operation (default 0)")


def add_force(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true", help="replace an existing output")


def add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def add_inventory(p: argparse.ArgumentParser) -> None:
    p.add_argument("--inventory", default="auto",
                   help="phone inventory of the corpus (auto, fr-ipa, fr-sampa, de-sampa, en-arpabet, en-ipa, ja-ipa)")
