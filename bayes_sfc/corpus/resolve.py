"""Open a corpus from the CLI's ``CORPUS`` argument.

=====================  ==================================================
spec                   corpus
=====================  ==================================================
``emodb:DIR``          EmoDB layout (:mod:`bayes_sfc.corpus.emodb`)
``mfa-svg:DIR``        wavs + MFA alignment plots (:mod:`bayes_sfc.corpus.mfa_svg`)
``synthetic[:SEED]``   the embedded corpus, generated (and cached) on demand
``DIR`` or manifest    a plain directory corpus (:mod:`bayes_sfc.corpus.directory`)
=====================  ==================================================
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .model import Corpus

__all__ = ["open_corpus"]


def open_corpus(spec: str, *, progress: bool = False, inventory: str = "auto") -> Corpus:
    """The corpus named by ``spec`` (see module docstring)."""
    kind, _, rest = spec.partition(":")
    if kind == "emodb" and rest:
        from .emodb import read_emodb

        return read_emodb(rest, progress=progress)
    if kind == "mfa-svg" and rest:
        from .mfa_svg import svg_corpus

        return svg_corpus(rest)
    if kind == "synthetic":
        try:
            seed = int(rest) if rest else 0
        except ValueError:
            raise InputError(None, f"synthetic corpus seed must be an integer, got {rest!r}") from None
        from ..synthetic import ensure_corpus
        from .directory import read_directory_corpus

        return read_directory_corpus(ensure_corpus(seed=seed, progress=progress), progress=progress)
    from .directory import read_directory_corpus

    if not Path(spec).exists():
        raise InputError(spec, "corpus not found (expected a folder with a manifest, emodb:DIR, "
                               "mfa-svg:DIR or synthetic[:SEED])")
    return read_directory_corpus(spec, inventory=inventory, progress=progress)
